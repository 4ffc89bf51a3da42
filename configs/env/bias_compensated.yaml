# The inertia env with the bias-compensated LSE embedded instead of the paper's LSE.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  estimator: bias_compensated
