# Gyro quantization alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  gyro_quantization_deg_s: 0.025
