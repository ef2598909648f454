# Independent-joint PID (notes 3.6) on the single link, horizontal: 0.2 rad step at t = 0.1 s.
# Gains in the notes' units at the motor shaft (theta_m = r q, u = K_m V / R). The nominal
# model from the robot: J = 1.697e-6 kg.m^2, B = 2.519e-4 N.m.s/rad, so k_i must stay below
# k_p (B + k_d) / J = 0.445 (eq 30).
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
joint_pid_controller:
  ros__parameters:
    k_p: [0.003]
    k_d: [0.0]
    k_i: [0.2]
    anti_windup: clamping
    reference:
      type: step
      amplitude: [0.2]
      start_time: 0.1
