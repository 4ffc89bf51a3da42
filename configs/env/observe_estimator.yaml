# The estimator's state (log10 cond, normalized estimate and SDs) in the observation.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  observe_estimator: true
