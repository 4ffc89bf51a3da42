# Per-jet thrust magnitude error alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  thrust_error: 0.05
