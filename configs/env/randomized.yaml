# The inertia env with a new plant each episode (the default): principal moments of Table 2
# times U(0.9, 1.1), principal axes turned by up to 10 deg, c.m. offset up to 2 cm per axis.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  plant: randomized
  moment_spread: 0.1
  axis_tilt_deg: 10.0
  com_offset_m: 0.02
