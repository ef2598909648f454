# The single-link PID of config/pid_disturbance.yaml tuned (notes 3.6): a 0.1 rad step at
# t = 0.1 s, then a 0.3 N.m load torque from t = 1 s. The objective is the ITAE of the step
# (0.1-1 s, time from the step) plus the ITAE of the load rejection (1-2 s, time from the load
# step), in rad.s^2 at the joint; every run must stay inside |V| < 12 V (the law never
# saturates: the saturation share is 0). Every proposal goes through the controller's own
# check first (Routh k_i < k_p (B + k_d) / J, eq 30, and the 1 kHz sampled loop's |z| < 1):
# a refused set is recorded, never simulated.
# The report compares the tuned gains with the scenario's own and with the notes' omega_n-zeta
# design (design_pid, a third pole at -pole_ratio omega_n): zeta = 0.7 at omega_n = 62 rad/s
# (the slowest with k_d >= 0: the motor alone is damped at B/J = 148 1/s), which asks 14.6 V
# at the step, and zeta = 1, pole_ratio 0.5 at omega_n = 60 rad/s, the fastest inside 12 V.
scenario: ../pid_disturbance.yaml
duration: 2.0
window: [0.1, 2.0]
options:
  itae_segments:
    step: [0.1, 1.0]
    load: [1.0, 2.0]
search:
  k_p: {low: 0.0003, high: 0.05, log: true}
  k_d: {low: 0.000001, high: 0.001, log: true}
  k_i: {low: 0.001, high: 30.0, log: true}
objectives:
  - name: itae
    metrics: {itae.step: 1.0, itae.load: 1.0}
    combine: mean
    direction: minimize
constraints:
  - {metric: saturation, max: 0.0}
trials: 150
sampler: {name: tpe, seed: 1}
baselines:
  design:
    design.omega_n: [62.0]
    design.zeta: [0.7]
    design.integral: true
  design_12V:
    design.omega_n: [60.0]
    design.zeta: [1.0]
    design.integral: true
    design.pole_ratio: 0.5
report_metrics: [rise_time, overshoot, settling_time, steady_state_error, max_error,
                 peak_voltage, saturation]
