# The single link (RE 25, 100:1, with dry friction) under FrictionCompensatedPD: 0.3 rad step.
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
    coulomb_friction: 0.0005
joint_pd_controller:
  ros__parameters:
    kp: [25.0]
    kd: [0.05]
    friction_voltage: [0.4]
    reference:
      type: step
      amplitude: [0.3]
      start_time: 0.02
