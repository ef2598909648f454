# Flexible joint, PD on the load (link) angle: must be gentler than on the motor angle; the
# stability check refuses gains that destabilise the nominal 4th-order loop.
sim_bridge:
  ros__parameters:
    robot: flexible_joint
    physics_step: 0.0001
    control_period: 0.001
    flexible:
      stiffness: 500.0
joint_pid_controller:
  ros__parameters:
    feedback: joint
    k_p: [0.003]
    k_d: [0.00005]
    k_i: [0.0]
    reference:
      type: step
      amplitude: [0.2]
      start_time: 0.05
