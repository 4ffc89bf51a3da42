# Per-axis gyro scale-factor error alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  gyro_scale_error: 0.01
