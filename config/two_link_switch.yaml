# Controller switching (issue 24, item 6) on the two-link arm: independent-joint PID owns the
# drives at t = 0; mid-move the drives go to inverse dynamics (computed torque, notes 5.3) and
# back, bumpless: each incoming law starts from the present state and the applied voltage.
# Both laws follow the same quintic move; both run all along (the one on standby answers
# every tick, its commands not applied, its integral held). `ros2 launch` this file with both
# controller nodes, or `robot-control run` it: the same switches at the same ticks.
sim_bridge:
  ros__parameters:
    robot: two_link_arm
    active_controller: /joint_pid_controller
    switch:
      at: [0.5, 1.0]
      to: [/inverse_dynamics_controller, /joint_pid_controller]
joint_pid_controller:
  ros__parameters:
    design:
      omega_n: [40.0]
      zeta: [1.0]
      integral: true
    derivative_on: error
    feedforward: true
    reference:
      type: quintic
      offset: [0.0, 0.0]
      amplitude: [1.0, -0.8]
      duration: 1.2
      start_time: 0.1
inverse_dynamics_controller:
  ros__parameters:
    space: joint
    kp: [400.0]
    kd: [40.0]
    reference:
      type: quintic
      offset: [0.0, 0.0]
      amplitude: [1.0, -0.8]
      duration: 1.2
      start_time: 0.1
