#!/usr/bin/env bash
# Soak the test suite: run the README's test command (`make test`) N times, each from a fresh
# clone of this checkout's HEAD, and print a table of failures per test id.
#
#   scripts/soak_tests.sh N [B]      # N runs; the last B of them with a CPU burner (default 0)
#
# The burner is one busy process pinned to core 0 (taskset, where available), started before
# its run and stopped by its PID after it. Each clone gets its own set-up (.venv, colcon build)
# as CI does; the pip cache is shared. Logs and the table stay in $SOAK_DIR (default: a new
# directory under ${TMPDIR:-/tmp}); the clones are removed unless KEEP_CLONES=1.
# Only committed work is tested (a clone of HEAD): commit first. SOAK_ARGS='tests/x.py' passes
# arguments to pytest (make test ARGS=...), to try the script on a few tests.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
N=${1:-}
B=${2:-0}
usage() { echo "usage: $0 N [B]   (N >= 1 runs, the last B <= N of them with a CPU burner)" >&2; exit 2; }
[[ "$N" =~ ^[1-9][0-9]*$ ]] || usage
[[ "$B" =~ ^[0-9]+$ ]] && [ "$B" -le "$N" ] || usage
SOAK_DIR=${SOAK_DIR:-$(mktemp -d "${TMPDIR:-/tmp}/parabot-soak.XXXXXX")}
mkdir -p "$SOAK_DIR"
head=$(git -C "$ROOT" rev-parse --short HEAD)
echo "soak: $N runs of 'make test' from fresh clones of $head ($B with a CPU burner); logs in $SOAK_DIR" >&2

burner_pid=""
stop_burner() {
  if [ -n "$burner_pid" ]; then
    kill -TERM "$burner_pid" 2>/dev/null || true
    wait "$burner_pid" 2>/dev/null || true
    burner_pid=""
  fi
}
trap stop_burner EXIT INT TERM

summary="$SOAK_DIR/runs.tsv"
: > "$summary"
for i in $(seq 1 "$N"); do
  clone="$SOAK_DIR/clone$i"
  log="$SOAK_DIR/run$i.log"
  rm -rf "$clone"
  git clone --quiet "$ROOT" "$clone"
  burn=no
  if [ "$i" -gt $((N - B)) ]; then
    burn=yes
    if command -v taskset >/dev/null 2>&1; then
      taskset -c 0 python3 -c 'while True: pass' &
    else
      python3 -c 'while True: pass' &
    fi
    burner_pid=$!
  fi
  t0=$(date +%s)
  set +e
  make -C "$clone" test ARGS="${SOAK_ARGS:-}" > "$log" 2>&1
  status=$?
  set -e
  t1=$(date +%s)
  stop_burner
  # pytest's last line, e.g. '2 failed, 406 passed in 230.1s' (-q) or '=== ... in 230.1s ==='
  result=$(grep -E '^(=+ )?[0-9]+ (passed|failed|errors?|skipped|deselected).* in [0-9.]+s' "$log" | tail -1 || true)
  printf '%s\t%s\t%s\t%s\t%s\n' "$i" "$burn" "$status" "$((t1 - t0))" "${result:-no pytest summary}" >> "$summary"
  printf 'soak: run %d/%d (burner %s): exit %d in %d s: %s\n' "$i" "$N" "$burn" "$status" "$((t1 - t0))" "${result:-no pytest summary}" >&2
  [ "${KEEP_CLONES:-0}" = 1 ] || rm -rf "$clone"
done

table="$SOAK_DIR/failures.md"
{
  echo "Soak of $head: $N runs of \`make test\` from fresh clones ($B with a CPU burner on one core), $(date -u +%Y-%m-%dT%H:%MZ)"
  echo
  echo '| run | burner | exit | seconds | pytest |'
  echo '|---|---|---|---|---|'
  while IFS=$'\t' read -r i burn status secs result; do
    echo "| $i | $burn | $status | $secs | $result |"
  done < "$summary"
  echo
  echo '| test id | failures | runs |'
  echo '|---|---|---|'
  for i in $(seq 1 "$N"); do
    grep -E '^(FAILED|ERROR) ' "$SOAK_DIR/run$i.log" 2>/dev/null \
      | sed -E 's/^(FAILED|ERROR) ([^ ]+).*/\2/' | sort -u | sed "s/\$/\t$i/" || true
  done | awk -F'\t' '{n[$1]++; r[$1] = r[$1] (r[$1] ? "," : "") $2}
                     END {for (t in n) printf "| %s | %d | %s |\n", t, n[t], r[t]}' | sort
} > "$table"
cat "$table"
failed_runs=$(awk -F'\t' '$3 != 0' "$summary" | wc -l)
echo "soak: $failed_runs of $N runs failed; table in $table" >&2
[ "$failed_runs" -eq 0 ]
