# Flexible joint, state feedback u = -k^T x + N r with the poles placed (notes section 4) and
# the state reconstructed by a Luenberger observer from the motor encoder alone.
sim_bridge:
  ros__parameters:
    robot: flexible_joint
    physics_step: 0.0001
    control_period: 0.001
    flexible:
      stiffness: 500.0
state_feedback_controller:
  ros__parameters:
    poles: [-60.0, -80.0, -200.0, -250.0]
    observer:
      enabled: true
      measurement: motor
      poles: [-300.0, -350.0, -400.0, -450.0]
    reference:
      type: step
      amplitude: [0.2]
      start_time: 0.05
