"""What the data can say at best: the gyro data model, the simulation passes of the rates'
sensitivities, Fisher information and the Cramér-Rao bound, and the posterior (Van Trees)
bounds, also interval by interval. Imports physics and world.
"""
