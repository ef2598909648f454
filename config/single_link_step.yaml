# Single motor-driven link (RE 25, 100:1), horizontal, minimal PD on voltage, 0.5 rad step.
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
    physics_step: 0.001
    control_period: 0.001
    current_limit: 2.5
joint_pd_controller:
  ros__parameters:
    kp: [20.0]
    kd: [0.0]
    reference:
      type: step
      amplitude: [0.5]
      start_time: 0.1
