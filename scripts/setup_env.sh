#!/usr/bin/env bash
# Idempotent, incremental set-up of the embedded ROS 2 Jazzy environment, then colcon build.
#  - a system ROS 2 Jazzy that is sourced (ROS_DISTRO=jazzy, rclpy importable) is used as is;
#  - otherwise a project-local venv (.venv) gets the pinned Jazzy wheels (requirements/).
# A second run with nothing changed only compares two hashes and exits.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV="$ROOT/.venv"
WS="$ROOT/ros_ws"
say() { printf 'setup: %s\n' "$*" >&2; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }
T0=$SECONDS
# progress LABEL LOG CMD...: run CMD with its output in LOG and, while it runs, print a line
# every PARABOT_PROGRESS_S seconds (5) with the elapsed time and CMD's last output line, so a
# first run is never silent for long; on failure the end of LOG goes to stderr.
progress() {
  local label=$1 log=$2 pid rc last t_start=$SECONDS tick=${PARABOT_PROGRESS_S:-5} n=0
  shift 2
  "$@" >"$log" 2>&1 &
  pid=$!
  while kill -0 "$pid" 2>/dev/null; do
    sleep 1
    n=$((n + 1))
    if [ $((n % tick)) = 0 ] && kill -0 "$pid" 2>/dev/null; then
      last=$(tail -n 1 "$log" 2>/dev/null | tr -d '\r' | cut -c1-90)
      say "$label: $((SECONDS - t_start)) s${last:+ ($last)}"
    fi
  done
  rc=0; wait "$pid" || rc=$?
  if [ "$rc" != 0 ]; then tail -n 40 "$log" >&2; return "$rc"; fi
  say "$label: done in $((SECONDS - t_start)) s"
}

# ---------------------------------------------------------------- prerequisites
if [ "${ROS_DISTRO:-}" = jazzy ] && python3 -c 'import rclpy' 2>/dev/null; then
  MODE=system
  PY=$(command -v python3)
else
  MODE=wheels
  PY=""
  for cand in ${PYTHON:-} python3.12 python3.11 python3.13 python3.10 python3; do
    if command -v "$cand" >/dev/null 2>&1 && "$cand" -c \
        'import sys; sys.exit(0 if (3, 10) <= sys.version_info[:2] <= (3, 13) else 1)' 2>/dev/null; then
      PY=$(command -v "$cand"); break
    fi
  done
  [ -n "$PY" ] || die "no Python 3.10-3.13 found (the ROS 2 Jazzy wheels exist for CPython 3.10-3.13): install one (Debian/Ubuntu: apt-get install python3 python3-venv) or set PYTHON=/path/to/python3.X"
  "$PY" -c 'import venv, ensurepip' 2>/dev/null || die "$PY has no venv/ensurepip module: install it (Debian/Ubuntu: apt-get install python3-venv)"
fi
command -v cmake >/dev/null 2>&1 || die "cmake not found (needed to build parabot_interfaces): install it (Debian/Ubuntu: apt-get install cmake)"
command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || die "no C compiler (cc/gcc) found (rosidl compiles the message type support): install one (Debian/Ubuntu: apt-get install build-essential)"
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 || die "no C++ compiler (c++/g++) found (rosidl compiles the C++ type support): install one (Debian/Ubuntu: apt-get install build-essential)"

# ---------------------------------------------------------------- Python environment
REQS=("$ROOT/requirements/python.txt")
[ "$MODE" = wheels ] && REQS+=("$ROOT/requirements/ros-jazzy.txt")
want=$( { echo "$MODE $("$PY" -V 2>&1)"; cat "${REQS[@]}"; } | sha1sum | cut -d' ' -f1)
have=$(cat "$VENV/.parabot-env-stamp" 2>/dev/null || true)
if [ "$want" != "$have" ] || [ ! -x "$VENV/bin/python" ]; then
  if [ ! -x "$VENV/bin/python" ] || [ "$(cat "$VENV/.parabot-mode" 2>/dev/null)" != "$MODE" ]; then
    rm -rf "$VENV"
    say "creating $VENV ($MODE mode, $("$PY" -V 2>&1))"
    venv_log=$(mktemp)
    if [ "$MODE" = system ]; then venv_args=(--system-site-packages); else venv_args=(); fi
    progress 'python -m venv' "$venv_log" "$PY" -m venv "${venv_args[@]}" "$VENV" \
      || die "$PY -m venv failed"
    rm -f "$venv_log"
    echo "$MODE" > "$VENV/.parabot-mode"
  fi
  say "installing Python packages (first run: a few minutes; a line every 5 s)"
  pip_log="$VENV/.pip-install.log"
  progress 'upgrading pip' "$pip_log" \
    "$VENV/bin/python" -m pip install --disable-pip-version-check --progress-bar off \
    --upgrade pip || die "pip upgrade failed (log: $pip_log)"
  if [ "$MODE" = system ]; then
    # numpy and friends come from the system ROS install, whose C extensions are built against it.
    grep -v -E '^(numpy|pyyaml|matplotlib)=' "$ROOT/requirements/python.txt" > "$VENV/.req-system.txt"
    progress 'pip install' "$pip_log" "$VENV/bin/python" -m pip install \
      --disable-pip-version-check --progress-bar off -r "$VENV/.req-system.txt" \
      || die "pip install failed (log: $pip_log)"
  else
    progress 'pip install' "$pip_log" "$VENV/bin/python" -m pip install \
      --disable-pip-version-check --progress-bar off "${REQS[@]/#/-r}" \
      || die "pip install failed (log: $pip_log)"
    say "fixing the CMake paths of the wheels"
    # Trap 1 of the wheels: their exported CMake files point at the build machine's Python.
    pyinc=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
    site=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    tag=$("$VENV/bin/python" -c 'import sys; print("cp%d%d" % sys.version_info[:2])')
    ver=$("$VENV/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
    { grep -rl "/opt/python/$tag-$tag" "$VENV/share" "$VENV/lib" --include='*.cmake' 2>/dev/null || true; } \
      | xargs -r sed -i "s#/opt/python/$tag-$tag/include/python$ver#$pyinc#g; s#/opt/python/$tag-$tag/lib/python$ver/site-packages#$site#g"
  fi
  echo "$want" > "$VENV/.parabot-env-stamp"
  rm -f "$WS/install/.parabot-build-stamp"
fi

# ---------------------------------------------------------------- colcon build
# One build at a time in this tree (parallel `make test` runs share ros_ws/).
mkdir -p "$WS"
exec 9>"$WS/.build.lock"
if command -v flock >/dev/null 2>&1; then flock 9; fi
src_hash=$(cd "$ROOT" && find ros_ws/src config -type f -not -path '*/test/*' \
  -not -name '*.pyc' -not -path '*/__pycache__/*' -print0 | sort -z | xargs -0 sha1sum | sha1sum | cut -d' ' -f1)
if [ "$src_hash" = "$(cat "$WS/install/.parabot-build-stamp" 2>/dev/null || true)" ] \
    && [ -f "$WS/install/setup.bash" ]; then
  exit 0
fi
say "colcon build of ros_ws (parabot_interfaces, parabot_model, parabot_control)"
(
  set +u
  # shellcheck disable=SC1091
  source "$VENV/bin/activate"
  if [ "$MODE" = wheels ]; then
    # Trap 2: without these, CMake finds no rosidl_typesupport_c.
    export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
    export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  fi
  cd "$WS"
  log="$WS/log/parabot-build.log"
  mkdir -p "$WS/log"
  progress 'colcon build' "$log" colcon build --event-handlers console_direct- \
    console_start_end+ --cmake-args -DBUILD_TESTING=OFF \
    || die "colcon build failed (full log: $log)"
)
echo "$src_hash" > "$WS/install/.parabot-build-stamp"
say "build done ($((SECONDS - T0)) s in all)"
