#!/usr/bin/env bash
# The embedded equivalent of `ros2 run parabot_control <node> [args]`: sources the workspace and
# execs the installed console script install/parabot_control/lib/parabot_control/<node>.
# If config/<node>.yaml exists it is passed as the node's parameter file FIRST, so that your own
# --ros-args (-p name:=value, --params-file mine.yaml) come after it and win where they set the
# same parameter; the rest of the YAML is kept. --no-node-config (anywhere in the arguments, taken
# out before the node sees them) leaves config/<node>.yaml out. One line on stderr says which
# parameter files the node gets.
set -eo pipefail
[ $# -ge 1 ] || { echo "usage: scripts/run_node.sh <node> [--no-node-config] [args...]" >&2; exit 2; }
node=$1; shift
# shellcheck disable=SC1091
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/env.sh"
exe="$PARABOT_ROOT/ros_ws/install/parabot_control/lib/parabot_control/$node"
if [ ! -x "$exe" ]; then
  echo "run_node: no node '$node'; installed: $(ls "$PARABOT_ROOT/ros_ws/install/parabot_control/lib/parabot_control" | tr '\n' ' ')" >&2
  exit 2
fi
args=()
use_config=1
yours=()
prev=''
for a in "$@"; do
  if [ "$a" = --no-node-config ]; then use_config=0; continue; fi
  args+=("$a")
  [ "$prev" = --params-file ] && yours+=("$a")
  prev=$a
done
params=()
config="$PARABOT_ROOT/config/$node.yaml"
if [ "$use_config" = 1 ] && [ -f "$config" ]; then
  # its own --ros-args section, closed by --, before the user's arguments
  params=(--ros-args --params-file "$config" --)
  files="config/$node.yaml"
else
  files=''
fi
for f in "${yours[@]}"; do files="${files:+$files, then }$f"; done
echo "run_node: $node: parameter files: ${files:-none}" >&2
exec "$exe" "${params[@]}" "${args[@]}"
