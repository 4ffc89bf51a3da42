"""The rigid body and its jets: mass properties and their parameter vector, the SAFER model
(Tables 1-2), jet selection, the equations of motion with their sensitivities, the gyro, and
the paper's maneuvers simulated end to end. Imports no other room.
"""
