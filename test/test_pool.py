"""rlfj_sim.pool: worker processes that return results in order and always stop."""
from __future__ import annotations

import operator
import subprocess
import sys

import pytest

from rlfj_sim.pool import ordered_map

from conftest import ROOT

# A process whose SIGTERM handler does not exit (as rclpy's, once rclpy.init has installed it)
# maps with a job that fails: the error must come out, and the pool must stop.
_FAILING_JOB_UNDER_A_SIGTERM_THAT_STAYS = """
import signal, time
from rlfj_sim.pool import ordered_map
signal.signal(signal.SIGTERM, lambda *_: None)
try:    # the first job fails at once, while both workers are still busy with the next ones
    list(ordered_map(time.sleep, [-1.0, 1.0, 1.0, 1.0, 1.0], 2))
except ValueError as exc:
    print('raised:', exc)
"""

_A_JOB_THAT_EXITS = """
import sys
from rlfj_sim.pool import ordered_map
try:
    list(ordered_map(sys.exit, ['refused', 'too'], 2))
except SystemExit as exc:
    print('raised:', exc)
"""


def test_results_come_in_order_over_two_processes_as_in_one():
    items = list(range(-20, 20))
    assert list(ordered_map(operator.neg, items, 2)) == [-x for x in items]
    assert list(ordered_map(operator.neg, items, 1)) == [-x for x in items]


def test_an_error_in_a_job_is_raised_in_the_caller():
    with pytest.raises(ValueError, match="invalid literal for int"):
        list(ordered_map(int, ['1', 'x'], 2))


def test_a_job_that_exits_is_raised_in_the_caller_not_waited_for():
    """A job's SystemExit (startup_plan's Problem refusing a config) ends its worker; without
    the guard its result never came and the map waited forever."""
    res = subprocess.run([sys.executable, '-c', _A_JOB_THAT_EXITS], cwd=ROOT,
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 0 and 'raised: refused' in res.stdout, (res.stdout, res.stderr)


def test_the_pool_stops_after_an_error_even_where_sigterm_does_not_stop_a_process():
    res = subprocess.run([sys.executable, '-c', _FAILING_JOB_UNDER_A_SIGTERM_THAT_STAYS],
                         cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    assert 'raised: sleep length must be non-negative' in res.stdout
