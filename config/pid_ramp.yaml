# Ramp tracking at 0.5 rad/s (joint) = 50 rad/s (motor). PD with derivative on measurement
# lags by (B + k_d) Omega / k_p; with feedforward u_ff = J theta_d'' + B theta_d' and the
# derivative on the error the lag vanishes (eqs 36-38).
sim_bridge:
  ros__parameters:
    robot: single_link
    gravity: false
joint_pid_controller:
  ros__parameters:
    k_p: [0.003]
    k_d: [0.0001]
    k_i: [0.0]
    derivative_on: error
    feedforward: true
    reference:
      type: ramp
      amplitude: [0.5]
      start_time: 0.1
