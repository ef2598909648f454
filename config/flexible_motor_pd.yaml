# Flexible joint (eqs 39-40, k = 500 N.m/rad), PD on the motor angle (notes 3.8): stable for
# all k_p, k_d > 0, but the link is left to the passive spring. Physics at 0.1 ms: the spring
# mode (~350 rad/s) needs omega h << 1; the controller still runs at 1 kHz.
sim_bridge:
  ros__parameters:
    robot: flexible_joint
    physics_step: 0.0001
    control_period: 0.001
    flexible:
      stiffness: 500.0
joint_pid_controller:
  ros__parameters:
    feedback: motor
    k_p: [0.003]
    k_d: [0.00005]
    k_i: [0.0]
    reference:
      type: step
      amplitude: [0.2]
      start_time: 0.05
