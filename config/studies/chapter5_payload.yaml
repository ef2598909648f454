# Chapter 5's comparison on the two-link arm (notes 5.3-5.6): computed torque, robust inverse
# dynamics (eq 73), robust passivity (eq 90) and adaptive (eq 95) following the same 3 Hz sine
# while carrying 1 kg that their models know only part of: model.payload_error from 0 (the
# model knows the whole kilogram) to -1 kg (it knows none of it), 10 noise seeds each (one
# encoder count of jitter). The notes' claim: the robust and adaptive laws hold the RMS error
# where computed torque loses it. `robot-control study plot` draws RMS error against the
# payload error, one line per law, with the band of the seeds and the predicted ultimate bound
# of the two robust laws (eq 73, eq 90); `--trace error` the error over the window per law.
scenarios:
  - ../two_link_payload_computed_torque.yaml
  - ../two_link_payload_robust.yaml
  - ../two_link_payload_passivity_robust.yaml
  - ../two_link_payload_adaptive.yaml
duration: 1.0
window: [0.5, 1.0]
set:
  sim_bridge.payload: 1.0
  sim_bridge.encoder_noise_counts: 1.0
grid:
  model.payload_error: {linspace: [-1.0, 0.0, 5]}
replicates: 10
metrics: [rms_error, max_error, rms_voltage, saturation, energy, estimate_error]
traces: {signals: [error], points: 100}
