# Full mass properties with the bias-compensated LSE, which removes most of the paper's 7n error.
env_id: MassProps/SaferMassProps-v0
env_kwargs:
  estimator: bias_compensated
