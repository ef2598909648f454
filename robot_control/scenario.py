"""Scenario files: ROS 2 parameter files (``node_name: ros__parameters: ...``).

The embedded runner reads the very files the nodes get with ``--params-file``: one
``sim_bridge`` section and one controller section named after its node -- or several, when
sim_bridge's ``active_controller`` names the one that owns the drives at t = 0 and
``switch.at`` / ``switch.to`` hand them to the others (robot_control.switching).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import re

import yaml

from robot_control.errors import ConfigError
from robot_control.params import flatten

SIM_SECTION = 'sim_bridge'
RECORDER_SECTION = 'recorder'
PLANNER_SECTION = 'planner'


# YAML 1.2 floats, as ROS's own parameter-file parser (yaml-cpp) reads them: PyYAML's YAML 1.1
# resolver takes ``2e1`` (no dot) for a string.
_FLOAT = re.compile(r'^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$|^[-+]?\.(?:inf|Inf|INF)$'
                    r'|^\.(?:nan|NaN|NAN)$')


_MERGE = 'tag:yaml.org,2002:merge'
_NO_MERGE = ("a YAML merge key '<<': ROS 2 merges no keys in a parameter file (and refuses "
             'the alias a merge names); write the keys out')


class _ParameterFileLoader(yaml.SafeLoader):
    """SafeLoader reading numbers like ``ros2 run --params-file`` and refusing what ROS's
    parser refuses or reads otherwise: duplicate keys, merge keys, anchors and aliases, keys
    that are not plain scalars."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            line = event.start_mark.line + 1
            if isinstance(index, yaml.ScalarNode) and index.tag == _MERGE:
                raise ConfigError(f'line {line}: {_NO_MERGE}')
            raise ConfigError(f'line {line}: a YAML alias (*{event.anchor}): a ROS 2 parameter '
                              "file takes none (rcl's parser: 'Will not support aliasing'); "
                              'write the value out')
        return super().compose_node(parent, index)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            line = key_node.start_mark.line + 1
            if key_node.tag == _MERGE:
                raise ConfigError(f'line {line}: {_NO_MERGE}')
            if not isinstance(key_node, yaml.ScalarNode):
                kind = 'list' if isinstance(key_node, yaml.SequenceNode) else 'mapping'
                raise ConfigError(f'line {line}: a key that is a {kind}; a parameter file names '
                                  'its keys with plain words')
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise ConfigError(f'line {line}: duplicate key {key!r} (first on line '
                                  f'{seen[key] + 1}); a parameter file names each key once')
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


_ParameterFileLoader.add_implicit_resolver('tag:yaml.org,2002:float', _FLOAT,
                                           list('-+0123456789.'))


def read_parameter_file(text: str) -> Any:
    """The YAML of a ROS 2 parameter file, numbers as ROS reads them, no duplicate keys."""
    return yaml.load(text, Loader=_ParameterFileLoader)  # noqa: S506 - a SafeLoader


@dataclass(frozen=True)
class Scenario:
    """The parsed file: flat (dotted) parameters per node."""

    path: Path | None
    sim: Mapping[str, Any]
    controller_name: str
    controller: Mapping[str, Any]
    extra: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    # every controller section (the one above included) when there are several: they run
    # side by side, switched by sim_bridge's switch.at / switch.to
    controllers: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


def _section(document: Mapping[str, Any], node: str, where: str) -> dict[str, Any]:
    body = document[node]
    if not isinstance(body, Mapping) or 'ros__parameters' not in body:
        raise ConfigError(f'{where}: {node}: expected a "ros__parameters" mapping')
    params = body['ros__parameters']
    if not isinstance(params, Mapping):
        raise ConfigError(f'{where}: {node}.ros__parameters must be a mapping')
    extra = [str(k) for k in body if k != 'ros__parameters']
    if extra:
        raise ConfigError(f'{where}: {node}: {extra[0]!r} beside ros__parameters is not read '
                          '(ROS takes only ros__parameters): move it inside')
    try:
        return flatten(params)
    except ConfigError as error:
        raise ConfigError(f'{where}: {node}: {error}') from None


def parse_scenario(document: Any, where: str = '<scenario>', path: Path | None = None
                   ) -> Scenario:
    """Check the structure and split the sections; the parameters are validated by consumers."""
    from robot_control.controllers import CONTROLLERS
    if not isinstance(document, Mapping):
        raise ConfigError(f'{where}: expected a mapping of node names')
    names = [str(k).lstrip('/') for k in document]
    document = {str(k).lstrip('/'): v for k, v in document.items()}
    if SIM_SECTION not in names:
        raise ConfigError(f'{where}: missing the "{SIM_SECTION}" section')
    controllers = [n for n in names if n in CONTROLLERS]
    unknown = [n for n in names if n not in CONTROLLERS and n not in (
        SIM_SECTION, RECORDER_SECTION, PLANNER_SECTION)]
    if unknown:
        raise ConfigError(f'{where}: unknown node {unknown[0]!r} (known: {SIM_SECTION}, '
                          f'{RECORDER_SECTION}, {PLANNER_SECTION}, {", ".join(CONTROLLERS)})')
    if not controllers:
        raise ConfigError(f'{where}: expected exactly one controller section, found none')
    extra = {n: _section(document, n, where) for n in names
             if n in (RECORDER_SECTION, PLANNER_SECTION)}
    sim = _section(document, SIM_SECTION, where)
    if len(controllers) == 1:
        return Scenario(path, sim, controllers[0], _section(document, controllers[0], where),
                        extra)
    return _switching(path, sim, {n: _section(document, n, where) for n in controllers}, extra,
                      where)


def _switching(path: Path | None, sim: dict[str, Any], sections: dict[str, dict[str, Any]],
               extra: dict[str, dict[str, Any]], where: str) -> Scenario:
    """A scenario of several controllers: the first owner and the switches name them."""
    from robot_control.switching import schedule
    first = str(sim.get('active_controller') or '').lstrip('/')
    listed = ', '.join(sections)
    if first not in sections:
        raise ConfigError(f'{where}: several controller sections ({listed}): '
                          'sim_bridge.active_controller names the one that owns the drives at '
                          f't = 0{f" (it names {first!r})" if first else ""}')
    for switch in schedule(sim, f'{where}: sim_bridge'):
        if switch.to.lstrip('/') not in sections:
            raise ConfigError(f'{where}: sim_bridge: switch.to names {switch.to}, which has no '
                              f'section here (controllers: {listed})')
    return Scenario(path, sim, first, sections[first], extra, sections)


def read_text_file(path: Path, what: str = 'a parameter file') -> str:
    """The text of ``path``, which must be UTF-8 (as ROS reads a parameter file); ConfigError
    says what it is otherwise (UTF-16 or UTF-32 by its byte-order mark, binary, unreadable)."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ConfigError(f'{path}: cannot read: {error.strerror or error}') from None
    for name, marks in (('UTF-32', (b'\xff\xfe\x00\x00', b'\x00\x00\xfe\xff')),
                        ('UTF-16', (b'\xff\xfe', b'\xfe\xff'))):
        if data.startswith(marks):
            raise ConfigError(f'{path}: {name} text; {what} is UTF-8 (convert it, e.g. iconv '
                              f'-f {name} -t UTF-8)')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as error:
        raise ConfigError(f'{path}: not UTF-8 text (byte 0x{data[error.start]:02x} at offset '
                          f'{error.start}): {what} is a UTF-8 YAML file') from None
    if '\x00' in text:
        raise ConfigError(f'{path}: a binary file (a NUL byte at offset {text.index(chr(0))}): '
                          f'{what} is a UTF-8 YAML file')
    return text


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file; ConfigError names the file, the line or the bad key."""
    path = Path(path)
    text = read_text_file(path)
    try:
        document = read_parameter_file(text)
    except ConfigError as error:
        raise ConfigError(f'{path}: {error}') from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        line = f' line {mark.line + 1}' if mark is not None else ''
        raise ConfigError(f'{path}:{line} malformed YAML: {getattr(error, "problem", error)}'
                          ) from None
    return parse_scenario(document, str(path), path)


def controller_class(scenario: Scenario, controller: type | None = None) -> type:
    """The class to build the scenario's controller from: the one registered under its
    section's name, or ``controller`` -- a subclass of it (a user's own law, which keeps its
    base's node name, parameters section and topics); ConfigError for anything else."""
    from robot_control.controllers import CONTROLLERS
    base = CONTROLLERS[scenario.controller_name]
    if controller is None:
        return base
    if not (isinstance(controller, type) and issubclass(controller, base)):
        raise ConfigError(f'{scenario.path or "the parameter file"} configures '
                          f'{scenario.controller_name} ({base.__name__}): the controller to '
                          f'build from it must be {base.__name__} or a subclass of it, got '
                          f'{controller!r}')
    if controller.NODE_NAME != base.NODE_NAME:
        raise ConfigError(f'{controller.__name__}.NODE_NAME is {controller.NODE_NAME!r}: a '
                          f'subclass of {base.__name__} runs as {base.NODE_NAME} (the section, '
                          'node and topic names of its parameter file)')
    return controller
