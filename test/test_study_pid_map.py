"""The PID stability map, coarse: the empirical boundary between settled and not is the
sampled-loop bound the controller checks (theory as the oracle), to within one grid cell."""

from __future__ import annotations

import yaml

from conftest import CONFIG
from robot_control.study.cli import run_study
from robot_control.study.plots import plot_results, summary
from robot_control.study.store import read_results
from robot_control.study.theory import pid_theory

SHIPPED = CONFIG / 'studies' / 'pid_stability_map.yaml'


def test_coarse_pid_map_follows_the_sampled_loop_bound(tmp_path):
    study = yaml.safe_load(SHIPPED.read_text())  # the shipped study, on a coarse grid
    study.update(scenario=str(CONFIG / 'pid_step.yaml'), duration=1.0, window=[0.1, 1.0],
                 grid={'k_p': {'linspace': [0.01, 0.05, 4]},
                       'k_i': {'linspace': [0.5, 9.5, 7]}}, metrics=['settled', 'rms_error'])
    path = tmp_path / 'map.yaml'
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    out = tmp_path / 'map.parquet'
    run_study(path, out, workers=2)
    rows = read_results(out).to_pylist()
    theory = pid_theory(CONFIG / 'pid_step.yaml')
    assert theory is not None
    k_ps = sorted({r['k_p'] for r in rows})
    k_is = sorted({r['k_i'] for r in rows})
    cell = {(r['k_p'], r['k_i']): r for r in rows}
    routh_differs = 0
    for k_p in k_ps:
        settled = [cell[k_p, k_i]['outcome'] == 'ok' and cell[k_p, k_i]['settled'] == 1.0
                   for k_i in k_is]
        stable = [theory.stable(k_p, k_i) for k_i in k_is]  # the controller's own check
        # one boundary per row: settled below it, not above (both empirically and in theory)
        empirical = sum(settled)
        assert settled == [True] * empirical + [False] * (len(k_is) - empirical), (k_p, settled)
        assert stable == [True] * sum(stable) + [False] * (len(k_is) - sum(stable))
        assert abs(empirical - sum(stable)) <= 1, (k_p, settled, stable)
        routh = sum(k_i < theory.routh_bound(k_p) for k_i in k_is)
        routh_differs += routh != sum(stable)
    assert routh_differs  # the coarse map still tells the sampled bound from eq 30's
    assert any('| 0.05 |' in line for line in summary(out))
    assert plot_results(out, tmp_path / 'map.png', 'settled').stat().st_size > 10_000
