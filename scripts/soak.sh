#!/usr/bin/env bash
# Soak of issue 6 (not part of the test run; 10 minutes by default): the whole system in
# realtime at 1 kHz, resident size of every node and the loop's queue figures sampled over
# time, pass/fail at the end (exit status 1 on a failure). Options: python -m benchmarks.soak --help.
exec bash "$(dirname "${BASH_SOURCE[0]}")/benchmark.sh" --module benchmarks.soak "$@"
