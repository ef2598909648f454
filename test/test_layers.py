"""Pure core, thin adapters: the core imports with rclpy blocked; control laws without MuJoCo."""

import pkgutil
import subprocess
import sys
import textwrap

import robot_control
import sim_bridge

ADAPTERS = ('robot_control.nodes', 'sim_bridge.node')
# what a real controller sees: measurements, references and a model, never the simulator
CONTROL_LAWS = ('robot_control.controllers', 'robot_control.dynamics', 'robot_control.params',
                'robot_control.references', 'robot_control.model', 'robot_control.signals')


def core_modules() -> list[str]:
    names = []
    for package in (robot_control, sim_bridge):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + '.'):
            if not info.name.startswith(ADAPTERS):
                names.append(info.name)
    return sorted(names)


def import_with_blocked(blocked: tuple[str, ...], modules) -> subprocess.CompletedProcess:
    code = textwrap.dedent(f'''
        import importlib, importlib.abc, sys
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in {blocked!r}:
                    raise ImportError(f'blocked import of {{name}}')
        sys.meta_path.insert(0, Block())
        for name in {list(modules)!r}:
            importlib.import_module(name)
        print('imported', len({list(modules)!r}))
    ''')
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)


def test_core_imports_with_rclpy_blocked():
    modules = core_modules()
    assert 'sim_bridge.plant' in modules and 'robot_control.runner' in modules
    result = import_with_blocked(('rclpy', 'rosidl_runtime_py', 'launch'), modules)
    assert result.returncode == 0, result.stderr


def test_control_laws_import_without_mujoco():
    result = import_with_blocked(('mujoco', 'rclpy'), CONTROL_LAWS)
    assert result.returncode == 0, result.stderr


def test_the_blocker_really_blocks():
    result = import_with_blocked(('mujoco',), ('sim_bridge.plant',))
    assert result.returncode != 0 and 'blocked import of mujoco' in result.stderr
