"""Documentation generated from the declarations, so the docs cannot drift from the code."""

from __future__ import annotations

from robot_control.params import ParamTable


def parameter_table(params: ParamTable, skip_prefix: str | None = None) -> str:
    """A markdown table: name, default, unit, run-time changeable, description with range."""
    rows = ['| parameter | default | unit | set at run time | description |',
            '|---|---|---|---|---|']
    for spec in params:
        if skip_prefix and spec.name.startswith(skip_prefix):
            continue
        limits = spec.limits()
        text = f'{spec.description} ({limits})' if limits else spec.description
        rows.append(f'| `{spec.name}` | `{spec.default}` | {spec.unit} | '
                    f'{"yes" if spec.runtime else "no"} | {text} |')
    return '\n'.join(rows)


def all_parameter_tables() -> str:
    """Every node's parameters, as docs/parameters.md shows them."""
    from robot_control.bag import RECORDER_PARAMETERS
    from robot_control.controllers import CONTROLLERS
    from robot_control.params import table
    from robot_control.planning.request import PLANNER_PARAMETERS
    from robot_control.references import REFERENCE_PARAMETERS
    from robot_control.tune.spec import TUNER_PARAMETERS
    from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
    parts = ['## sim_bridge', '', parameter_table(SIM_BRIDGE_PARAMETERS), '']
    for name, cls in CONTROLLERS.items():
        parts += [f'## {name}', '', parameter_table(cls.PARAMETERS, 'reference.'), '']
    parts += ['## reference.* (every controller: the built-in signal; a JointTrajectory on '
              '`~/reference` replaces it)', '', parameter_table(table(REFERENCE_PARAMETERS)),
              '', '## recorder', '', parameter_table(RECORDER_PARAMETERS), '',
              '## planner', '', parameter_table(PLANNER_PARAMETERS), '',
              '## tuner', '', parameter_table(TUNER_PARAMETERS)]
    return '\n'.join(parts)
