"""Parameters declared once: name, unit, range, description, default.

The same declaration gives the ROS node its ParameterDescriptors (see ``nodes``) and gives
every consumer -- node, embedded runner, replay -- one validation routine, so a value that the
node would refuse is refused everywhere, with the same message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

from robot_control.errors import ConfigError, GainError

Value = Any  # bool | int | float | str | list[float] | list[str]


def exact(number: float) -> str:
    """``number`` as ``:g`` writes it where that reads back as the same number, else in full
    (2147483648, not 2.14748e+09): a limit is printed as it is."""
    text = f'{number:g}'
    if not math.isfinite(number) or float(text) == number:
        return text
    return str(int(number)) if float(number).is_integer() else repr(float(number))


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``per_joint`` parameters are lists with one float per joint; a single number is broadcast.
    ``runtime`` says whether the value may change while the node runs (ROS read_only otherwise).
    """

    name: str
    default: Value
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    per_joint: bool = False
    runtime: bool = True
    strict_minimum: bool = False
    length: int | None = None  # a fixed-length list of floats (not per joint); a default
    # list of floats without length or per_joint takes a list of any (non-zero) length
    numbers: bool = False  # a list of floats of any length, empty included (a schedule)

    def limits(self) -> str:
        """'one of a, b' or 'range [low, high]' ('' when unconstrained)."""
        if self.choices:
            return f'one of {", ".join(self.choices)}'
        if self.minimum is None and self.maximum is None:
            return ''
        low = '-inf' if self.minimum is None else exact(self.minimum)
        high = 'inf' if self.maximum is None else exact(self.maximum)
        return f'range [{low}, {high}]'

    def describe(self) -> str:
        """One line for descriptors: description, unit and limits."""
        text = self.description
        if self.unit:
            text += f' [{self.unit}]'
        limits = self.limits()
        return f'{text} {limits}' if limits else text

    def validate(self, value: Value, n_joints: int | None = None) -> Value:
        """Return the normalised value, or raise GainError naming this parameter and the rule."""
        if self.length is not None:
            if not isinstance(value, Sequence) or isinstance(value, str) \
                    or len(value) != self.length:
                raise GainError(f'{self.name}: expected a list of {self.length} numbers, '
                                f'got {value!r}')
            return [self._check_number(v) for v in value]
        if self.per_joint:
            values = [value] if isinstance(value, (int, float)) and not isinstance(value, bool) \
                else value
            if not isinstance(values, Sequence) or isinstance(values, str):
                raise GainError(f'{self.name}: expected a number or a list of numbers, '
                                f'got {value!r}')
            if len(values) == 0 and self.default == []:
                return []  # unset: the consumer's own default (e.g. the MJCF value)
            if n_joints is not None and len(values) == 1 and n_joints > 1:
                values = list(values) * n_joints
            if n_joints is not None and len(values) != n_joints:
                raise GainError(f'{self.name}: expected {n_joints} values (one per joint), '
                                f'got {len(values)}')
            return [self._check_number(v) for v in values]
        if self.numbers:
            if not isinstance(value, Sequence) or isinstance(value, str):
                raise GainError(f'{self.name}: expected a list of numbers, got {value!r}')
            return [self._check_number(v) for v in value]
        if isinstance(self.default, list) and self.default \
                and all(isinstance(v, float) for v in self.default):  # numbers, any length
            if not isinstance(value, Sequence) or isinstance(value, str) or not value:
                raise GainError(f'{self.name}: expected a list of numbers, got {value!r}')
            return [self._check_number(v) for v in value]
        if isinstance(self.default, list):  # a list of strings (topic names and the like)
            if not isinstance(value, Sequence) or isinstance(value, str) \
                    or not all(isinstance(v, str) for v in value):
                raise GainError(f'{self.name}: expected a list of strings, got {value!r}')
            return list(value)
        if isinstance(self.default, bool):
            if not isinstance(value, bool):
                raise GainError(f'{self.name}: expected true or false, got {value!r}')
            return value
        if isinstance(self.default, str):
            if not isinstance(value, str):
                raise GainError(f'{self.name}: expected a string, got {value!r}')
            if self.choices and value not in self.choices:
                raise GainError(f'{self.name}={value!r} is not one of {", ".join(self.choices)}')
            return value
        if isinstance(self.default, int):
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    value = int(value)
                else:
                    raise GainError(f'{self.name}: expected an integer, got {value!r}')
            return int(self._check_number(value))
        return self._check_number(value)

    def _check_number(self, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise GainError(f'{self.name}: expected a number, got {value!r}')
        number = float(value)
        if not math.isfinite(number):
            raise GainError(f'{self.name}={number} is not finite')
        given = str(value) if isinstance(value, int) else exact(number)  # (as written)
        if self.minimum is not None:
            if self.strict_minimum and number <= self.minimum:
                raise GainError(f'{self.name}={given} must be > {exact(self.minimum)}')
            if number < self.minimum:
                raise GainError(f'{self.name}={given} is below the minimum '
                                f'{exact(self.minimum)}')
        if self.maximum is not None and number > self.maximum:
            raise GainError(f'{self.name}={given} is above the maximum {exact(self.maximum)}')
        return number


@dataclass(frozen=True)
class ParamTable:
    """An ordered set of ParamSpecs for one node."""

    specs: tuple[ParamSpec, ...]
    _index: dict[str, ParamSpec] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, '_index', {s.name: s for s in self.specs})

    def __getitem__(self, name: str) -> ParamSpec:
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __iter__(self):
        return iter(self.specs)

    def defaults(self) -> dict[str, Value]:
        """Every parameter at its default."""
        return {s.name: s.default for s in self.specs}

    def resolve(self, given: Mapping[str, Value], n_joints: int | None = None,
                where: str = 'parameters') -> dict[str, Value]:
        """Defaults overlaid with ``given`` (flat, dotted names), all validated.

        An unknown name raises ConfigError naming it; a bad value raises GainError.
        """
        unknown = [name for name in given if name not in self._index]
        if unknown:
            known = ', '.join(s.name for s in self.specs)
            raise ConfigError(f'{where}: unknown parameter {unknown[0]!r} (known: {known})')
        values = self.defaults()
        values.update(given)
        return {s.name: s.validate(values[s.name], n_joints) for s in self.specs}

    def update(self, current: Mapping[str, Value], changes: Mapping[str, Value],
               n_joints: int | None = None) -> dict[str, Value]:
        """Current values with ``changes`` applied and validated; ``current`` is not modified."""
        for name in changes:
            if name not in self._index:
                raise GainError(f'unknown parameter {name!r}')
            if not self._index[name].runtime:
                raise GainError(f'{name} cannot change at run time (restart the node)')
        merged = dict(current)
        merged.update({n: self._index[n].validate(v, n_joints) for n, v in changes.items()})
        return merged


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested YAML mappings to ROS-style dotted names: {'wall': {'k': 1}} -> {'wall.k': 1};
    ConfigError for a name given twice, once dotted and once nested (``wall.position: 0.3``
    beside ``wall: {position: 0.6}``: which one runs would be the file's order)."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        inner = flatten(value, f'{name}.') if isinstance(value, Mapping) else {name: value}
        twice = sorted(set(inner) & set(flat))
        if twice:
            raise ConfigError(f'parameter {twice[0]} given twice (dotted and nested): give it '
                              'once')
        flat.update(inner)
    return flat


def table(specs: Iterable[ParamSpec]) -> ParamTable:
    """Build a ParamTable from specs, refusing duplicate names."""
    specs = tuple(specs)
    names = [s.name for s in specs]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise ValueError(f'duplicate parameter names: {sorted(duplicates)}')
    return ParamTable(specs)
