# Table 6's gravity-gradient torque alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  gravity_gradient_torque_nm: 7.6e-5
