# Plausible errors of the real jetpack: a 1990s quartz rate-gyro package and SAFER's cold-gas
# jets. Each error is drawn per episode, uniform within its bound (massprops_env/core/world/errors.py);
# the estimators are given only the nominal jets and gyro. The single-source presets
# (thrust_error.yaml ... solar_pressure.yaml) hold each of these values alone.
env_id: MassProps/SaferInertia-v0
env_kwargs:
  # Cold-gas (GN2) jets fed through a pressure regulator: thrust varies with regulated
  # pressure, nozzle tolerance and gas temperature; +-5 % per jet is a typical tolerance band
  # for small cold-gas thrusters (an assumption: SAFER's own jet specification is not public).
  thrust_error: 0.05
  # Thrust-vector misalignment of a small nozzle plus its mounting on the backpack: up to
  # 1 deg (an assumption of the usual order for bolted cold-gas jets).
  jet_misalignment_deg: 1.0
  # Residual in-run bias of a quartz rate sensor after its pre-maneuver zeroing: quartz rate
  # sensors of the period (QRS-11 class) quote short-term bias stability of a few
  # thousandths of a deg/s but drift by tenths over temperature; 0.05 deg/s (half the noise
  # SD of Table 1) is the uncorrected part over a one-minute maneuver (an assumption).
  gyro_bias_range_deg_s: 0.05
  # Scale-factor error over temperature of the same sensor class: about 1 %.
  gyro_scale_error: 0.01
  # Input-axis alignment of three single-axis sensors in their block, and of the block on
  # the backpack: up to 0.5 deg per axis.
  gyro_misalignment_deg: 0.5
  # A 12-bit converter over a +-50 deg/s range: 100/4096 = 0.024 deg/s per count, rounded
  # up to 0.025 (an assumption of a typical data path; the paper does not give it).
  gyro_quantization_deg_s: 0.025
  # Table 6 of the paper (300 km, worst case), each as a constant torque in a random body
  # direction over the maneuver: gravity gradient 0.76e-4, aerodynamic drag 7.00e-4, solar
  # radiation 0.05e-4 N m.
  gravity_gradient_torque_nm: 7.6e-5
  aero_torque_nm: 7.0e-4
  solar_torque_nm: 5.0e-6
