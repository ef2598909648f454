"""A study's workers keep the models they built: each robot is compiled for MuJoCo and parsed
by Pinocchio once per process, every plant and controller getting its own copy -- and the
copies give the numbers a fresh build gives."""

from __future__ import annotations

import ast
import inspect
import textwrap

import numpy as np
import pytest

from conftest import CONFIG
from robot_control.scenario import load_scenario
from robot_control.study.engine import PoolEngine, worker_cache_info
from robot_control.study.spec import Task
from sim_bridge import robots
from sim_bridge.robots import BUILD_KEYS, build_robot


def _task(index, k_p, seed, scenario='pid_step'):
    return Task(index, f'id{index}', str(CONFIG / f'{scenario}.yaml'), scenario,
                {'k_p': k_p}, {'seed': seed}, {'k_p': [k_p]}, seed, 0.05, (0.0, None),
                ('rms_error',), {}, ())


def test_a_pool_worker_builds_each_robot_once():
    engine = PoolEngine(1)
    rows = []
    try:
        tasks = [_task(i, k_p, seed) for i, (k_p, seed) in
                 enumerate([(0.003, 0), (0.004, 1), (0.005, 2), (0.006, 3)])]
        engine.run(tasks, rows.append)
        assert [r['outcome'] for r in rows] == ['ok'] * 4
        before = engine._executor.submit(worker_cache_info).result()
        engine.run([_task(4, 0.007, 4, 'pid_step')], rows.append)
        after = engine._executor.submit(worker_cache_info).result()
    finally:
        engine.close()
    # four runs of one robot: one compile, three copies of it (gains and seeds shape no model)
    assert before['mujoco'] == (3, 1)
    assert before['pinocchio'][1] == 1 and before['pinocchio'][0] >= 3
    assert after['mujoco'] == (4, 1) and after['pinocchio'][1] == 1


def test_build_keys_are_every_override_the_build_reads():
    """The cache's key must hold each override build_robot's work and describe read."""
    read = set()
    for function in (robots._compile, robots.describe):
        tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                    node.func.attr == 'get' and isinstance(node.func.value, ast.Name) and \
                    node.func.value.id == 'overrides':
                read.add(node.args[0].value)
            if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and \
                    node.value.id == 'overrides':
                read.add(node.slice.value)
    assert read and read <= set(BUILD_KEYS), read - set(BUILD_KEYS)


@pytest.mark.parametrize('name', ['two_link_wall_impedance', 'pid_step'])
def test_a_cached_model_is_a_fresh_build_and_its_own_copy(name):
    sim = dict(load_scenario(CONFIG / f'{name}.yaml').sim)
    cached, description = build_robot(sim['robot'], sim)
    again, same = build_robot(sim['robot'], sim)
    fresh, built = build_robot(sim['robot'], sim, edit=lambda spec: None)  # never cached
    assert same is description and built == description
    assert again is not cached
    for field in ('body_mass', 'body_inertia', 'dof_damping', 'dof_armature', 'actuator_gear',
                  'geom_size', 'opt.gravity'):
        head, _, tail = field.partition('.')
        value = (lambda m: getattr(getattr(m, head), tail)) if tail else \
            (lambda m: getattr(m, field))
        assert np.array_equal(value(cached), value(fresh)), field
    cached.opt.timestep = 0.123  # a plant's edit stays in its copy
    assert build_robot(sim['robot'], sim)[0].opt.timestep != 0.123
    other = {'payload': 0.5} if name != 'pid_step' else {'voltage_limit': 6.0}
    assert build_robot(sim['robot'], {**sim, **other})[1] != description  # another model


@pytest.mark.parametrize('name', ['pid_step', 'two_link_wall_impedance'])
def test_the_runner_keeps_the_state_fields_a_collector_would(name):
    """run(keep_state=...) gives, row for row, what a per-tick Collector gathers."""
    from robot_control.runner import run
    from robot_control.study.metrics import COLLECTED, Collector
    scenario = load_scenario(CONFIG / f'{name}.yaml')
    collector = Collector()
    by_call = run(scenario, 0.15, on_tick=collector)
    expected = collector.finish(by_call.final_state)
    kept = run(scenario, 0.15, keep_state=COLLECTED)
    assert set(kept.states) == set(expected) and expected
    for field, rows in kept.states.items():
        assert len(rows) == kept.ticks == 150
        assert np.array_equal(np.asarray(rows, dtype=float), expected[field]), field
