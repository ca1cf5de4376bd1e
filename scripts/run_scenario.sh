#!/usr/bin/env bash
# Sets up (quick when already done) and runs the paper's scenario end to end: every node its own
# process over DDS, actuator 2 failed at t = 3 s through /fail_actuator, all recorded to an MCAP
# bag under bags/, with the best configuration the project has (config/tuned.yaml; the paper's
# own numbers: --params-file config/paper.yaml). Arguments go to bringup (bringup --help).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
# shellcheck source=scripts/env.sh
source scripts/env.sh
exec bringup --params-file config/tuned.yaml "$@"
