# Source this file (bash) for a shell with the venv, ROS 2 and the built
# workspace on the paths:   source scripts/env.sh [kilted|jazzy]
# With a system ROS 2 already sourced, it only adds the workspace overlay.
_ns_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ -n "${ROS_DISTRO:-}" ] && [ -z "${NUTATION_ROS_WHEELS:-}" ] && [ -n "${AMENT_PREFIX_PATH:-}" ] \
   && [ -z "${1:-}" ]; then
  _ns_distro=$ROS_DISTRO; _ns_system=1
else
  _ns_distro=${1:-${NUTATION_ROS:-kilted}}; _ns_system=0
fi
case "$_ns_distro" in kilted) _ns_sfx="" ;; *) _ns_sfx="-$_ns_distro" ;; esac
if [ ! -f "$_ns_root/ros_ws/install$_ns_sfx/setup.bash" ]; then
  echo "scripts/env.sh: ros_ws/install$_ns_sfx is missing; run 'make setup' first" >&2
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1090,SC1091
source "$_ns_root/.venv$_ns_sfx/bin/activate"
if [ "$_ns_system" = 0 ]; then
  export NUTATION_ROS_WHEELS=$_ns_distro
  export ROS_DISTRO=$_ns_distro ROS_VERSION=2 ROS_PYTHON_VERSION=3
  case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
    export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
  case ":${CMAKE_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *)
    export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
fi
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
# shellcheck disable=SC1090,SC1091
source "$_ns_root/ros_ws/install$_ns_sfx/setup.bash"
export NUTATION_SIM_ROOT=$_ns_root
unset _ns_root _ns_distro _ns_sfx _ns_system
