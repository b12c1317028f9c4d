# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# Sourced by the top-level scripts: create or refresh .venv at the repo root from the
# pinned requirement files, then install this package into it (editable) and build the
# deepc_ros_interfaces messages into it (scripts/_interfaces.sh).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
PY="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -c 'import sys; assert sys.version_info >= (3, 10), "Python >= 3.10 needed, found " + sys.version' 
  echo "[venv] creating $VENV" >&2
  "$PY" -m venv "$VENV"
fi
STAMP="$VENV/.deepc_ros_stamp"
WANT="$(cat "$ROOT/requirements.txt" "$ROOT/requirements-dev.txt" "$ROOT/requirements-build.txt" "$ROOT/setup.py" | sha256sum | cut -d' ' -f1)"
# The interface package is rebuilt when its files, its build steps or the pins change.
IFACE_STAMP="$VENV/.deepc_ros_interfaces_stamp"
IFACE_WANT="$( { echo "$WANT"; cd "$ROOT" && cat scripts/_interfaces.sh tools/fix_rosidl_paths.py \
  && find deepc_ros_interfaces -type f ! -name '*.pyc' -print0 | LC_ALL=C sort -z | xargs -0 sha256sum; } \
  | sha256sum | cut -d' ' -f1)"
_venv_current() { [ -f "$1" ] && [ "$(cat "$1")" = "$2" ]; }
if ! _venv_current "$STAMP" "$WANT" || ! _venv_current "$IFACE_STAMP" "$IFACE_WANT"; then
  # One installer at a time per venv (scripts and tests may start together); the subshell
  # holds the lock, so no node started later inherits it.
  (
    flock 9
    if ! _venv_current "$STAMP" "$WANT"; then
      echo "[venv] installing pinned requirements" >&2
      "$VENV/bin/python" -m pip install --disable-pip-version-check -q pip==26.3
      "$VENV/bin/python" -m pip install --disable-pip-version-check -q -r "$ROOT/requirements.txt" \
        -r "$ROOT/requirements-dev.txt" -r "$ROOT/requirements-build.txt"
      "$VENV/bin/python" -m pip install --disable-pip-version-check -q --no-deps --no-build-isolation -e "$ROOT"
      echo "$WANT" > "$STAMP"
    fi
    if ! _venv_current "$IFACE_STAMP" "$IFACE_WANT"; then
      bash "$ROOT/scripts/_interfaces.sh" "$VENV"
      echo "$IFACE_WANT" > "$IFACE_STAMP"
    fi
  ) 9>"$VENV/.deepc_ros_install.lock"
fi
export PATH="$VENV/bin:$PATH"
# Every rclpy process of this project discovers peers on this host only.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MPLBACKEND=Agg
