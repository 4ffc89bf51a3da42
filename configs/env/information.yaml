# The inertia env rewarded by the information of its data: the decrease of log10 of the
# Cramér-Rao bound of the data so far on the true plant (info["crlb_I"]), not the LSE.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  reward_mode: crlb
