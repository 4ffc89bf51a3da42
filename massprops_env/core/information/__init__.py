"""What the data can say at best: the gyro data model, the passes of the rates' sensitivities,
Fisher information and the Cramér-Rao bound, and the posterior (Van Trees) bounds, also as an
episode runs. Imports physics and world.
"""
