"""The estimators of the mass properties from gyro data and their error figures: the paper's
least-squares estimator (batch, incremental, bias-compensated), its augmented variant,
maximum likelihood and MAP. Imports physics, world and information.
"""
