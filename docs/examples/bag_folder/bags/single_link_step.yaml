# The parameter file bags/single_link_step.mcap was recorded with (0.05 s of sim).
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
joint_pd_controller:
  ros__parameters:
    kp: [20.0]
    kd: [0.0]
    reference:
      type: step
      amplitude: [0.5]
      start_time: 0.02
