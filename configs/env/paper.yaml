# The paper's idealised world (Tanygin & Williams 1997): perfect jets, a gyro with white noise
# only, no environmental torque. Every error field at 0 (the default): today's trajectories,
# bit for bit.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  thrust_error: 0.0
  jet_misalignment_deg: 0.0
  gyro_bias_range_deg_s: 0.0
  gyro_scale_error: 0.0
  gyro_misalignment_deg: 0.0
  gyro_quantization_deg_s: 0.0
  gravity_gradient_torque_nm: 0.0
  aero_torque_nm: 0.0
  solar_torque_nm: 0.0
