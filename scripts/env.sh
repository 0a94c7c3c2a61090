# Source me (bash): the project's environment for every script, test and node process.
#   source scripts/env.sh        (from any folder; needs scripts/setup.sh to have run)
# Activates .venv, points ament_index and CMake at it, keeps DDS discovery on this host.
# ROS_DOMAIN_ID is left to the caller (tests and launch_graph.sh pick a fresh one).
_tems_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [[ ! -x "$_tems_root/.venv/bin/python" ]]; then
    echo "scripts/env.sh: $_tems_root/.venv missing; run scripts/setup.sh first" >&2
    unset _tems_root
    return 1 2>/dev/null || exit 1
fi
export TRACKED_EMS_ROOT="$_tems_root"
export VIRTUAL_ENV="$_tems_root/.venv"
case ":$PATH:" in
    *":$VIRTUAL_ENV/bin:"*) ;;
    *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;;
esac
unset PYTHONHOME
export AMENT_PREFIX_PATH="$VIRTUAL_ENV"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset ROS_LOCALHOST_ONLY  # deprecated in Jazzy; the discovery range above replaces it
# Node logs go under the repo (ROS default is ~/.ros/log); callers may override.
export ROS_LOG_DIR="${ROS_LOG_DIR:-$_tems_root/log/ros}"
export PYTHONUNBUFFERED=1
unset _tems_root
