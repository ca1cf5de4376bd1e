#!/usr/bin/env bash
# The benchmark of issue 5 (not part of the test run; about 6 minutes): sets up if needed, then
# prints every figure with its conditions and target and writes them as JSON
# (bags/benchmark_<UTC time>.json). Options: python -m benchmarks.run --help.
# (scripts/soak.sh runs benchmarks.soak the same way: first argument --module benchmarks.soak.)
set -euo pipefail
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MODULE=benchmarks.run
if [ "${1:-}" = --module ]; then MODULE="$2"; shift 2; fi
bash "$REPO/scripts/setup.sh"
# shellcheck disable=SC1091
source "$REPO/scripts/env.sh"
cd "$REPO"
exec python -m "$MODULE" "$@"
