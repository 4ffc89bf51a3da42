# Gyro sensing-axis misalignment alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  gyro_misalignment_deg: 0.5
