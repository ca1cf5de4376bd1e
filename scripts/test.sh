#!/usr/bin/env bash
# Sets up (quick when already done) and runs the test suite; arguments go to pytest.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
# shellcheck source=scripts/env.sh
source scripts/env.sh
exec python -m pytest -q --durations=15 test "$@"
