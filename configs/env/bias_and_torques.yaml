# The gyro bias and Table 6's three environmental torques together, at their flight.yaml
# magnitudes: the errors that the bias- and torque-augmented ML estimator models.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  gyro_bias_range_deg_s: 0.05
  gravity_gradient_torque_nm: 7.6e-5
  aero_torque_nm: 7.0e-4
  solar_torque_nm: 5.0e-6
