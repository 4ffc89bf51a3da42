# Table 6's aerodynamic-drag torque alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  aero_torque_nm: 7.0e-4
