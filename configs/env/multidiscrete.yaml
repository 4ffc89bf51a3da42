# One choice per rotation and translation axis, through SAFER's jet-select rules.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  action_mode: multidiscrete
