# Full mass properties: inertia matrix and centre of mass, 64 s and 68 jet-seconds (the
# thrusting maneuver's), randomized plants.
env_id: MassProps/SaferMassProps-v0
env_kwargs:
  plant: randomized
