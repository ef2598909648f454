# Step load torque tau_l = 0.3 N.m on the joint at t = 1 s (d = +tau_l / r at the motor).
# PD leaves e_ss = +D / k_p = 0.003 / 0.003 = 1 rad at the motor (0.01 rad at the joint);
# the integral removes it. The README's tuning example starts from k_i: [0.0].
# Bounds for these k_p, k_d: Routh k_i < k_p (B + k_d) / J = 0.622; sampled at 1 kHz the
# loop is stable up to k_i = 0.54 (the controller checks both).
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
    load_torque: [0.3]
    load_torque_step_time: 1.0
joint_pid_controller:
  ros__parameters:
    k_p: [0.003]
    k_d: [0.0001]
    k_i: [0.1]
    reference:
      type: step
      amplitude: [0.1]
      start_time: 0.1
