# Force control under an uncertain environment (notes 7.4): impedance control pressing the
# tool 2 cm beyond a wall (config/two_link_wall_impedance.yaml), the target stiffness K_d
# (the translational entries; the rotational ones kept) against the wall's stiffness k_e. At
# rest K_d and k_e act in series: F = K_d k_e / (K_d + k_e) x 0.02 m. mean_force over the
# last 0.3 s is the steady force; force_error is measured against the nominal cell's 7.41 N.
scenario: ../two_link_wall_impedance.yaml
duration: 1.2
window: [0.9, 1.2]
grid:
  impedance.stiffness:
    values:
      - [200.0, 200.0, 200.0, 20.0, 20.0, 20.0]
      - [400.0, 400.0, 400.0, 20.0, 20.0, 20.0]
      - [800.0, 800.0, 800.0, 20.0, 20.0, 20.0]
  wall.stiffness: {logspace: [1000.0, 20000.0, 4]}
options:
  force_target: 7.41
metrics: [mean_force, max_force, force_error, rms_error, peak_current, saturation]
