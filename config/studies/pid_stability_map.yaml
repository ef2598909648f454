# The single-link PID stability map (notes 3.6): k_p x k_i at k_d = 0, the step of
# config/pid_step.yaml made small (0.01 rad: far from the 12 V limit, so the loop is the linear
# one the theory describes). allow_unstable lets the cells the controller would refuse run:
# they diverge or oscillate. `robot-control study plot` draws the Routh bound
# k_i < k_p (B + k_d) / J (eq 30) and the sampled-loop bound the controller checks (|z| < 1 at
# the 1 ms control period) on the map; the empirical boundary (settled or not) follows the
# sampled one.
scenario: ../pid_step.yaml
duration: 1.5
window: [0.1, 1.5]
set:
  allow_unstable: true
  anti_windup: none
  reference.amplitude: [0.01]
grid:
  k_p: {linspace: [0.005, 0.05, 20]}
  k_i: {linspace: [0.25, 9.75, 20]}
metrics: [settled, settling_time, overshoot, rms_error, max_error, peak_voltage, saturation]
