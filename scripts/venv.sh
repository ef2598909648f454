# Sourced by scripts/demo and scripts/test: make .venv (once) and install the package into it.
# Re-installs when setup.py changes. Needs only python3 (>= 3.10) with venv, and PyPI.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${ROBOT_CONTROL_VENV:-$ROOT/.venv}"
PYTHON="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "creating $VENV" >&2
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip
fi
STAMP="$VENV/.robot_control-installed"
EXTRAS="test"
if [ -f /opt/ros/jazzy/setup.bash ]; then EXTRAS="test,ros"; fi
WANT="$(cat "$ROOT/setup.py" | sha256sum | cut -c1-16)-$EXTRAS"
if [ "$(cat "$STAMP" 2>/dev/null || true)" != "$WANT" ]; then
  echo "installing robot_control[$EXTRAS] into $VENV" >&2
  "$VENV/bin/python" -m pip install -q -e "$ROOT[$EXTRAS]"
  echo "$WANT" > "$STAMP"
fi
