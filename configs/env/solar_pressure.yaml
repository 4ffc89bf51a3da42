# Table 6's solar-radiation torque alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  solar_torque_nm: 5.0e-6
