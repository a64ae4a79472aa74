# Source me (bash): the parabot environment — venv, ROS 2 Jazzy (wheels or system), ros_ws overlay.
# make demo / make test / make run do this for you.
_parabot_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
_parabot_u=$-
set +u
# shellcheck disable=SC1091
source "$_parabot_root/.venv/bin/activate"
if [ "$(cat "$_parabot_root/.venv/.parabot-mode" 2>/dev/null)" = wheels ]; then
  export AMENT_PREFIX_PATH="$_parabot_root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$_parabot_root/.venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
# shellcheck disable=SC1091
source "$_parabot_root/ros_ws/install/setup.bash"
case $_parabot_u in *u*) set -u ;; esac
export PARABOT_ROOT="$_parabot_root"
unset _parabot_root _parabot_u
