# Quadrotor of J. Petit, BSc thesis, Univ. Stuttgart 2016, Table 5.2.
mass: 0.45           # kg
gravity: 9.81        # m/s^2
drag_model: quadratic      # D(v) = k |v| v
drag: [0.1, 0.1, 0.2]
tilt_max: [0.05, 0.05]     # [theta_max, phi_max], rad
f_max: 5.2245        # N, total thrust
gains:
  k1z: 100.0
  k2z: 20.0
  k1_angle: 100.0
  k2_angle: 15.0
  k1_pos: [1.2, 1.2]
  k2_pos: [1.0, 1.0]
