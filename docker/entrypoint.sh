#!/usr/bin/env bash
# Container entrypoint: source the workspace, then run the command.
#
#   IMAGE                         the default CMD (the demo)
#   IMAGE dynamics [ARGS...]      a nutation_sim executable by name (lib/nutation_sim/)
#   IMAGE run nutation_sim dynamics [ARGS...]    the same, spelt as with ros2 run
#   IMAGE COMMAND [ARGS...]       anything else, e.g. make test, python, bash
ROOT=${NUTATION_SIM_ROOT:-/opt/nutation-sim}
DISTRO=${NUTATION_ROS:-kilted}
# (before set -u: colcon's setup.bash reads unset variables)
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh" "$DISTRO" >/dev/null || exit 1
set -uo pipefail
case "$DISTRO" in kilted) SFX="" ;; *) SFX="-$DISTRO" ;; esac
LIB="$ROOT/ros_ws/install$SFX/nutation_sim/lib/nutation_sim"

[ $# -gt 0 ] || set -- make -o setup demo
if [ "$1" = run ] && [ $# -ge 3 ] && [ "$2" = nutation_sim ]; then
  shift 2
fi
if [ -x "$LIB/$1" ] && [[ "$1" != */* ]]; then
  exe=$1; shift
  exec "$LIB/$exe" "$@"
fi
exec "$@"
