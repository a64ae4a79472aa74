#!/usr/bin/env bash
# Run a command inside the parabot environment (after scripts/setup_env.sh).
set -eo pipefail
# shellcheck disable=SC1091
source "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/env.sh"
cd "$PARABOT_ROOT"
exec "$@"
