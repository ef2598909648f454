"""Style as the ROS Python code (ruff.toml: 99 columns, single quotes); mypy on the core."""

import subprocess
import sys

from conftest import REPO


def test_ruff_is_clean():
    result = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--output-format',
                             'concise', str(REPO)], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_clean_on_the_core():
    result = subprocess.run([sys.executable, '-m', 'mypy', '--config-file',
                             str(REPO / 'setup.cfg'), '--cache-dir', str(REPO / '.mypy_cache')],
                            capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stdout + result.stderr
