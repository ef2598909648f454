# Impedance control (notes 7.4, eq 111 with errata 24) pressing the tool 2 cm beyond a wall
# whose stiffness is uncertain: k_e from 2,000 to 10,000 N/m (5 walls, every trial runs all
# five; config/two_link_wall_impedance.yaml otherwise). Searched: the target damping B_d of the
# three translational axes (M_d = 1 kg, K_d = 400 N/m kept). Objective: the worst force
# overshoot over the walls (% of the steady force, the mean |F| over the last 0.2 s);
# constraints: on every wall the tool never bounces off it once in contact (|F| never falls
# below 5 % of the steady force again), and the force settles within 5 % by 1 s after the
# move starts.
# Every proposal is first the controller's own check: B_d/M_d sampled at 1 kHz must leave the
# target impedance's error dynamics inside the unit circle (B_d above about 2,000 N.s/m is
# refused, never simulated). The report compares the tuned B_d with the scenario's 40 (critical
# damping of M_d, K_d in free space) and with the contact's critical damping on the stiffest
# wall, 2 sqrt(M_d (K_d + k_e)) = 204 N.s/m.
scenario: ../two_link_wall_impedance.yaml
duration: 1.2
window: [0.1, 1.2]
grid:
  wall.stiffness: {linspace: [2000.0, 10000.0, 5]}
options:
  force_settle: 0.2
search:
  impedance.damping: {low: 0.5, high: 4000.0, log: true, vector: [x, x, x, 2.0, 2.0, 2.0]}
objectives:
  - {metric: force_overshoot, combine: worst}
constraints:
  - {metric: force_dropouts, max: 0.0}
  - {metric: force_settling_time, max: 1.0}
trials: 40
sampler: {name: tpe, seed: 2}
baselines:
  critical_stiff_wall:
    impedance.damping: [204.0, 204.0, 204.0, 2.0, 2.0, 2.0]
report_metrics: [max_force, mean_force, force_settling_time, force_dropouts, peak_current,
                 saturation]
