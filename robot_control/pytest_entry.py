"""The ``pytest11`` entry point ``robot_control_bags``: nothing at all unless a run names it.

pytest loads every installed entry point; this one adds no option, fixture, marker or ini key
until the run enables it with ``-p robot_control_bags`` (on the command line, or in the
``addopts`` of the package's pytest configuration). Then it registers the bag replay plugin,
``robot_control.testing.plugin`` (which a conftest may also name in ``pytest_plugins``).
"""

from __future__ import annotations

from typing import Any

NAME = 'robot_control_bags'
PLUGIN = 'robot_control.testing.plugin'


def enabled(plugins: Any) -> bool:
    """Whether the ``-p`` arguments (``early_config.known_args_namespace.plugins``) name us."""
    return NAME in [str(p).strip() for p in plugins or ()]


def pytest_load_initial_conftests(early_config: Any) -> None:
    """Register the plugin when ``-p robot_control_bags`` was given (before the conftests
    and the final parse of the command line, so its ``--update-goldens`` is known)."""
    if not enabled(getattr(early_config.known_args_namespace, 'plugins', None)):
        return
    manager = early_config.pluginmanager
    if manager.get_plugin(PLUGIN) is None:
        import importlib
        manager.register(importlib.import_module(PLUGIN), PLUGIN)
