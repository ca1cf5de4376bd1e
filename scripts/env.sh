# shellcheck shell=bash
# Environment of rlfj, for bash: `source scripts/env.sh` (from anywhere) after `bash scripts/setup.sh`.
# Activates .venv (ROS 2 Jazzy from PyPI wheels) and the colcon install/ overlay (rlfj_msgs,
# rlfj_control), so that `python`, `rclpy`, `rlfj_msgs` and install/rlfj_control/lib/rlfj_control/<exe>
# work. AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH are reset to this venv: do not mix with a system ROS.
# Safe under `set -euo pipefail` (ROS setup files use unset variables; -u is restored afterwards).

if [ -z "${BASH_VERSION:-}" ]; then
  echo "scripts/env.sh: source it from bash" >&2
  # shellcheck disable=SC2317
  return 1 2>/dev/null || exit 1
fi

_rlfj_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -x "$_rlfj_root/.venv/bin/python" ] || [ ! -f "$_rlfj_root/install/setup.bash" ]; then
  echo "scripts/env.sh: $_rlfj_root is not set up; run: bash $_rlfj_root/scripts/setup.sh" >&2
  unset _rlfj_root
  return 1
fi

case $- in *u*) _rlfj_had_u=1 ;; *) _rlfj_had_u=0 ;; esac
set +u

unset PYTHONHOME COLCON_PREFIX_PATH
export AMENT_PREFIX_PATH="$_rlfj_root/.venv"
export CMAKE_PREFIX_PATH="$_rlfj_root/.venv"
# shellcheck disable=SC1091
source "$_rlfj_root/.venv/bin/activate"
# Adds install/rlfj_msgs and install/rlfj_control to AMENT_PREFIX_PATH, PYTHONPATH, LD_LIBRARY_PATH.
# shellcheck disable=SC1091
source "$_rlfj_root/install/setup.bash"

# The ROS hooks leave a trailing ':' (an empty entry means the current directory): drop it.
LD_LIBRARY_PATH="${LD_LIBRARY_PATH%:}"
PYTHONPATH="${PYTHONPATH%:}"

export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Keep DDS discovery on this machine unless told otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RLFJ_ROOT="$_rlfj_root"
# The executables `ros2 run rlfj_control <exe>` would run, by name (no ros2cli on PyPI).
export PATH="$_rlfj_root/install/rlfj_control/lib/rlfj_control:$PATH"

if [ "$_rlfj_had_u" = 1 ]; then set -u; fi
unset _rlfj_root _rlfj_had_u
