"""The bag replay pytest plugin: one test per recorded bag, goldens rewritten only on request.

Enabled by ``-p robot_control_bags`` (the ``pytest11`` entry point, see
robot_control.pytest_entry), usually in the ``addopts`` of the package's pytest configuration,
or by ``pytest_plugins = ['robot_control.testing.plugin']`` in its top conftest.py. It adds:

- the marker ``robot_control_bags(folder, params=None)``: the test owns the bags
  ``folder/*.mcap`` (relative to the test file), each replayed with the parameter file of the
  same name in ``params`` (default: the bag folder), e.g. ``bags/step.mcap`` with
  ``config/step.yaml``;
- the fixture ``bag_case``: the test runs once per bag (its id is the bag's name), and gets a
  ``BagCase``, whose ``assert_replays(controller=..., tolerance=..., allow=...)`` asserts
  that the bag replays (``robot_control.testing.assert_bag_replays``; a failure's plot goes
  to the test's ``tmp_path``);
- the option ``--update-goldens``: ``assert_replays`` then records each bag again with the
  embedded runner (its duration kept) instead of comparing; the terminal summary lists every
  bag rewritten and whether its commands changed. Without the option no bag is ever written.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import pytest

MARKER = 'robot_control_bags'
FIXTURE = 'bag_case'
OPTION = '--update-goldens'
PROPERTY = 'robot_control_golden'


def pytest_addoption(parser: pytest.Parser) -> None:
    """``--update-goldens``."""
    group = parser.getgroup('robot_control_bags', 'robot_control bag replay tests')
    group.addoption(OPTION, action='store_true', default=False,
                    help='record every bag of the bag_case tests again with the embedded '
                    'runner (same duration) instead of replaying it; lists what changed')


def pytest_configure(config: pytest.Config) -> None:
    """The marker."""
    config.addinivalue_line(
        'markers', f'{MARKER}(folder, params=None): the bags folder/*.mcap (relative to the '
        'test file) the bag_case fixture runs the test over, each with the parameter file '
        'of its name in params (default: the bag folder)')


@dataclass(frozen=True)
class BagCase:
    """One bag of a ``robot_control_bags`` folder and its parameter file."""

    name: str
    bag: Path
    params: Path
    output_dir: Path
    update: bool = False
    node: Any = None

    def assert_replays(self, controller: Any = None,
                       tolerance: float | Mapping[str, float] | None = None,
                       allow: Mapping[str, int] | None = None) -> Any:
        """Assert the bag replays through ``controller`` (a subclass of the class the
        parameter file's section names; default that class); with ``--update-goldens``,
        record it again instead (the same duration) and say so in the summary. Returns
        ``robot_control.testing.Replayed``."""
        __tracebackhide__ = True
        from robot_control.testing import assert_bag_replays
        if not self.params.is_file():
            pytest.fail(f'{self.bag} has no parameter file: expected {self.params}',
                        pytrace=False)
        if self.update:
            return self._rewrite(controller, tolerance, allow)
        return assert_bag_replays(self.bag, self.params, tolerance, controller=controller,
                                  allow=allow, output_dir=self.output_dir)

    def _rewrite(self, controller: Any, tolerance: Any, allow: Any) -> Any:
        from robot_control.errors import RobotControlError
        from robot_control.testing import (BagReplayError, assert_bag_replays, bag_duration,
                                           record_bag)
        duration = bag_duration(self.bag, self.params)
        if duration <= 0.0:
            pytest.fail(f'{self.bag}: no joint states, so no duration to record it again for; '
                        'record it with robot_control.testing.record_bag', pytrace=False)
        try:
            assert_bag_replays(self.bag, self.params, tolerance, controller=controller,
                               allow=allow, output_dir=self.output_dir)
            change = 'its commands unchanged'
        except BagReplayError as error:
            first = str(error).splitlines()[1:2]
            change = 'changed: ' + (first[0].strip() if first else 'see the replay')
        except RobotControlError as error:
            change = f'the old bag did not replay ({error})'
        record_bag(self.params, self.bag, duration, controller=controller)
        line = f'rewrote {self.bag} ({duration:g} s of sim), {change}'
        if self.node is not None:
            self.node.user_properties.append((PROPERTY, line))
        return assert_bag_replays(self.bag, self.params, tolerance, controller=controller,
                                  allow=allow, output_dir=self.output_dir)


@dataclass(frozen=True)
class _Problem:
    """A marker's folder that gives no bag to test: the test fails saying why."""

    message: str


def _cases(metafunc: pytest.Metafunc) -> tuple[list[Any], list[str]]:
    marker = metafunc.definition.get_closest_marker(MARKER)
    where = Path(str(metafunc.definition.path)).parent
    if marker is None:
        return [_Problem(f'{FIXTURE} needs @pytest.mark.{MARKER}("folder") on the test '
                         '(or its module): the folder of the bags to replay')], ['no-marker']
    if not marker.args:
        return [_Problem(f'@pytest.mark.{MARKER}: name the folder of the bags')], ['no-folder']
    folder = Path(os.path.normpath(where / str(marker.args[0])))
    params = Path(os.path.normpath(where / str(marker.kwargs.get('params', marker.args[0]))))
    unknown = set(marker.kwargs) - {'params'}
    if unknown:
        return [_Problem(f'@pytest.mark.{MARKER}: unknown argument(s) '
                         f'{", ".join(sorted(unknown))} (it takes folder, params=)')], ['bad']
    if not folder.is_dir():
        return [_Problem(f'@pytest.mark.{MARKER}: no folder {folder}')], ['no-folder']
    bags = sorted(folder.glob('*.mcap'))
    if not bags:
        return [_Problem(f'@pytest.mark.{MARKER}: no *.mcap bag in {folder}')], ['no-bags']
    return [(b, params / f'{b.stem}.yaml') for b in bags], [b.stem for b in bags]


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """One test per bag of the marker's folder, for tests that take ``bag_case``."""
    if FIXTURE in metafunc.fixturenames:
        cases, ids = _cases(metafunc)
        metafunc.parametrize(FIXTURE, cases, ids=ids, indirect=True)


@pytest.fixture
def bag_case(request: pytest.FixtureRequest, tmp_path: Path) -> BagCase:
    """A bag of the test's ``robot_control_bags`` folder with its parameter file."""
    case = request.param
    if isinstance(case, _Problem):
        pytest.fail(case.message, pytrace=False)
    bag, params = case
    return BagCase(bag.stem, bag, params, tmp_path, bool(request.config.getoption(OPTION)),
                   request.node)


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int,
                            config: pytest.Config) -> None:
    """With ``--update-goldens``: every bag rewritten, and whether its commands changed."""
    if not config.getoption(OPTION):
        return
    lines = [value for reports in terminalreporter.stats.values() for report in reports
             for key, value in getattr(report, 'user_properties', ()) if key == PROPERTY
             and getattr(report, 'when', 'call') == 'call']
    terminalreporter.section('robot_control goldens')
    for line in lines:
        terminalreporter.write_line(line)
    terminalreporter.write_line(f'{len(lines)} bag(s) rewritten' if lines else
                                'no bag rewritten (no bag_case test ran)')
