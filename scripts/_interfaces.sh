#!/usr/bin/env bash
# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# Build the deepc_ros_interfaces messages (ament_cmake + rosidl, from the pip wheels of
# requirements-build.txt) and install them into the venv itself:
#
#   bash scripts/_interfaces.sh VENV        (scripts/_venv.sh runs it when the messages or pins change)
#
# `colcon build --merge-install --install-base VENV` puts the Python package into the venv's
# site-packages, the typesupport libraries into VENV/lib and the .msg/.idl/.json files into
# VENV/share/deepc_ros_interfaces, next to those of the message wheels. VENV/lib is on the
# library path of every venv interpreter already (the ros-wheels-bootstrapper .pth re-executes
# python with it), so importing and publishing the messages needs no environment variable.
# The build folder and colcon's log stay inside the venv (VENV/var/deepc_ros_interfaces).
set -euo pipefail
VENV="${1:?usage: _interfaces.sh VENV}"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WORK="$VENV/var/deepc_ros_interfaces"
# cmake is the venv's own (the cmake wheel pinned in requirements-build.txt): the machine needs
# only Python and a C/C++ compiler.
[ -x "$VENV/bin/cmake" ] || {
  echo "[interfaces] $VENV/bin/cmake not found: install requirements-build.txt into the venv (it pins the cmake wheel)" >&2
  exit 1
}
for tool in cc c++; do
  command -v "$tool" >/dev/null 2>&1 || {
    echo "[interfaces] $tool not found: building deepc_ros_interfaces needs a C/C++ compiler (e.g. apt-get install g++, or dnf install gcc-c++)" >&2
    exit 1
  }
done
mkdir -p "$WORK"
# The wheels' CMake exports name the include folders of the machine that built them.
"$VENV/bin/python" "$ROOT/tools/fix_rosidl_paths.py" --prefix "$VENV" >"$WORK/fix_rosidl_paths.log"
echo "[interfaces] building deepc_ros_interfaces into $VENV" >&2
START=$SECONDS
# AMENT_PREFIX_PATH = the venv alone: rosidl finds its typesupports through the ament index
# there (and nothing a user sourced elsewhere gets mixed in).
if ! env -u COLCON_PREFIX_PATH -u CMAKE_PREFIX_PATH AMENT_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH" \
    "$VENV/bin/colcon" --log-base "$WORK/log" build \
    --base-paths "$ROOT/deepc_ros_interfaces" --build-base "$WORK/build" \
    --install-base "$VENV" --merge-install --event-handlers console_direct- \
    --cmake-args "-DPython3_EXECUTABLE=$VENV/bin/python" -DBUILD_TESTING=OFF \
    -DCMAKE_BUILD_TYPE=Release >"$WORK/build.log" 2>&1; then
  echo "[interfaces] colcon build failed; the end of $WORK/build.log:" >&2
  tail -n 30 "$WORK/build.log" >&2
  exit 1
fi
"$VENV/bin/python" -c "import deepc_ros_interfaces.msg" \
  || { echo "[interfaces] built, but deepc_ros_interfaces.msg does not import from $VENV/bin/python" >&2; exit 1; }
echo "[interfaces] built in $((SECONDS - START)) s" >&2
