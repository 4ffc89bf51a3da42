# Per-axis gyro bias alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  gyro_bias_range_deg_s: 0.05
