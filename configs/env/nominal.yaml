# The inertia env on Table 2's plant exactly (the paper's setting, noise as on orbit).
env_id: MassProps/SaferInertia-v0
env_kwargs:
  plant: nominal
