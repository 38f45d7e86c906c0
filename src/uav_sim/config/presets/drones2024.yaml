# Quadrotor of Huang et al., Drones 8(7):340, 2024, Table 1.
# The paper lists f_t,max = 5.35 N, which cannot lift 1.5 kg (m g = 14.7 N).
# We read it as the limit of one rotor: f_max = 4 x 5.35 N = 21.4 N total thrust.
# The paper gives no controller gains; we use the thesis' (petit2016) gains.
mass: 1.5            # kg
gravity: 9.8         # m/s^2
drag_model: linear   # D(v) = k v   (paper eq. 36)
drag: [0.15, 0.15, 0.30]   # k1, k2, k3
tilt_max: [0.05, 0.05]     # [theta_max (pitch), phi_max (roll)], rad
f_max: 21.4          # N, total thrust (4 x 5.35 N per rotor)
gains:
  k1z: 100.0         # altitude P, N/m
  k2z: 20.0          # altitude D, N s/m
  k1_angle: 100.0    # attitude P, 1/s^2
  k2_angle: 15.0     # attitude D, 1/s
  k1_pos: [1.2, 1.2] # horizontal position P, rad/m  [x, y]
  k2_pos: [1.0, 1.0] # horizontal position D, rad s/m [x, y]
