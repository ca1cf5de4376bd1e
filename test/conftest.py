"""Shared test fixtures and paths.

Isolation: every pytest run claims its own ROS_DOMAIN_ID (a lock file per domain id, held for
the whole run, so two runs on one machine never share a domain) and keeps DDS discovery on
localhost. Both are set before anything in this process or its children starts DDS.
"""
from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'
DOMAIN_IDS = range(1, 101)     # Fast DDS ports stay valid well beyond this


def _claim_domain_id() -> tuple[int, object]:
    lock_dir = Path(tempfile.gettempdir())
    for domain in DOMAIN_IDS:
        handle = open(lock_dir / f'rlfj-test-domain-{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError('every ROS_DOMAIN_ID in 1..100 is held by another test run')


DOMAIN_ID, _DOMAIN_LOCK = _claim_domain_id()
os.environ['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)


def executable(name: str) -> str:
    """An installed rlfj_control executable (install/rlfj_control/lib/rlfj_control/<name>)."""
    path = shutil.which(name)
    if path is None or 'rlfj_control' not in path:
        pytest.fail(f'executable {name} not found: run the tests through scripts/test.sh')
    return path


def run_command(argv: list[str], timeout: float, log: Path,
                env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run a command to completion, its output to ``log`` (printed when a test fails); ``env``:
    variables added to this process's environment."""
    with open(log, 'w') as out:
        proc = subprocess.run(argv, stdout=out, stderr=subprocess.STDOUT, timeout=timeout,
                              stdin=subprocess.DEVNULL,
                              env=None if env is None else {**os.environ, **env})
    print(log.read_text()[-20000:])
    return proc


# --- ROS fixtures: a node in the test process, node processes stopped at teardown. ---

@pytest.fixture
def ros_node(request):
    """An rclpy node in the test process (own context) and a ``spin()`` to call while
    waiting: ``node, spin = ros_node``. Destroyed with its context after the test."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.context.Context()
    # No rclpy signal handlers in pytest's process: Ctrl-C stays pytest's.
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('test_' + request.node.name.split('[')[0][:40], context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, lambda: executor.spin_once(timeout_sec=0.05)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)


@pytest.fixture
def node_process():
    """Factory: ``node_process('rlfj_control.nodes.recorder', ['--ros-args', ...])`` starts
    ``python -m`` that module (repository sources first on PYTHONPATH) as a
    :class:`helpers.NodeProcess`; every process it started is stopped after the test."""
    from helpers import NodeProcess

    started: list[NodeProcess] = []

    def start(module: str, args=(), **kwargs) -> NodeProcess:
        proc = NodeProcess(module, args, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()
