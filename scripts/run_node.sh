#!/usr/bin/env bash
# The embedded equivalent of `ros2 run parabot_control <node> [args]`: sources the workspace and
# execs the installed console script install/parabot_control/lib/parabot_control/<node>.
# If config/<node>.yaml exists it is passed as the node's parameter file, unless you give
# --ros-args yourself.
set -eo pipefail
[ $# -ge 1 ] || { echo "usage: scripts/run_node.sh <node> [args...]" >&2; exit 2; }
node=$1; shift
# shellcheck disable=SC1091
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/env.sh"
exe="$PARABOT_ROOT/ros_ws/install/parabot_control/lib/parabot_control/$node"
if [ ! -x "$exe" ]; then
  echo "run_node: no node '$node'; installed: $(ls "$PARABOT_ROOT/ros_ws/install/parabot_control/lib/parabot_control" | tr '\n' ' ')" >&2
  exit 2
fi
params=()
case " $* " in *" --ros-args "*) ;; *)
  [ -f "$PARABOT_ROOT/config/$node.yaml" ] && params=(--ros-args --params-file "$PARABOT_ROOT/config/$node.yaml") ;;
esac
exec "$exe" "$@" "${params[@]}"
