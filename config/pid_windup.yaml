# Saturation and windup (notes 3.8): a 1 rad step needs far more than V_max = 12 V, the
# integrator winds up while the output is saturated. Compare anti_windup: none / clamping /
# conditional / back_calculation (overshoot is largest with none).
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
joint_pid_controller:
  ros__parameters:
    k_p: [0.003]
    k_d: [0.0]
    k_i: [0.3]
    anti_windup: none
    integral_limit: [0.02]
    reference:
      type: step
      amplitude: [1.0]
      start_time: 0.05
