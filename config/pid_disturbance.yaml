# Step load torque tau_l = 0.3 N.m on the joint at t = 1 s (d = +tau_l / r at the motor).
# P control leaves e_ss = +D / k_p = 0.003 / 0.003 = 1 rad at the motor (0.01 rad at the
# joint); PID (k_i > 0) removes it. Set k_i: [0.0] to see the P/PD offset.
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
    load_torque: [0.3]
    load_torque_step_time: 1.0
joint_pid_controller:
  ros__parameters:
    k_p: [0.003]
    k_d: [0.0]
    k_i: [0.2]
    reference:
      type: step
      amplitude: [0.1]
      start_time: 0.1
