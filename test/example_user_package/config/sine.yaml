# The single link (RE 25, 100:1, with dry friction) under FrictionCompensatedPD: a sine of 30 rad/s (4.8 Hz).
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
      type: sine
      amplitude: [0.2]
      frequency: 30.0
