# Per-jet thrust direction misalignment alone, at its flight.yaml magnitude (see flight.yaml for the source of the value).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  jet_misalignment_deg: 1.0
