"""Running the real node processes for a benchmark: params files, bringup, plant + controller.

Every process of a benchmark uses the ROS_DOMAIN_ID that test/conftest.py claims (one lock
file per domain id, shared with the test runs, so a benchmark and a test run never meet) and
discovery on localhost, with the transports bringup gives the nodes.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'

sys.path.insert(0, str(ROOT / 'test'))
import conftest  # noqa: E402,F401  claims this run's ROS_DOMAIN_ID, localhost discovery

from rlfj_control.bringup import localhost_transport_env  # noqa: E402

from benchmarks.procs import children, command_name, cpu_s, rss_mib  # noqa: E402


def with_joints(config: Path, n: int, plant: dict | None = None,
                controller: dict | None = None) -> dict:
    """A params file's contents with n joints named joint1..n: every per-joint parameter
    (params.py: one entry per joint) of one entry, given or default, repeated n times; then
    the given plant and controller values."""
    from rlfj_control.core.params import CONTROLLER_PARAMS, PLANT_PARAMS

    data = yaml.safe_load(Path(config).read_text())
    common = data['/**']['ros__parameters']
    if n != 1 and common.get('model') == 'two_link':
        raise ValueError(f'{config}: two_link has two joints, not {n}')
    common['joints'] = [f'joint{j + 1}' for j in range(n)]
    for node, specs in (('plant', PLANT_PARAMS), ('controller', CONTROLLER_PARAMS)):
        values = data.setdefault(node, {'ros__parameters': {}})['ros__parameters']
        for spec in specs:
            if spec.length != 'joints':
                continue
            where = values if spec.name in values or spec.name not in common else common
            value = list(where.get(spec.name, spec.default))
            if len(value) == 1:
                where[spec.name] = value * n
    data['plant']['ros__parameters'].update(plant or {})
    data['controller']['ros__parameters'].update(controller or {})
    return data


def write_params(data: dict, path: Path) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def node_env(workdir: Path, executor: str | None = None, wait: str | None = None) -> dict:
    """The nodes' environment: this run's domain, localhost, bringup's transports; the
    executor (RLFJ_EXECUTOR) and the loop's wait mode (RLFJ_WAIT) where given."""
    env = localhost_transport_env(os.environ, workdir)
    if executor:
        env['RLFJ_EXECUTOR'] = executor
    if wait:
        env['RLFJ_WAIT'] = wait
    env['PYTHONUNBUFFERED'] = '1'
    return env


class Proc:
    """A child process whose output lines are collected (and optionally echoed)."""

    def __init__(self, argv: list[str], env: dict, echo: bool = False, cwd: Path = ROOT):
        self.proc = subprocess.Popen(argv, env=env, cwd=str(cwd), stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        self.lines: list[str] = []
        self.echo = echo
        self._pump = threading.Thread(target=self._read, daemon=True)
        self._pump.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))
            if self.echo:
                print('    | ' + line.rstrip('\n'), flush=True)

    def text(self) -> str:
        return '\n'.join(self.lines)

    def wait_for(self, pattern: str, timeout: float) -> re.Match:
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if m := rx.search(line):
                    return m
            if self.proc.poll() is not None:
                time.sleep(0.3)
                for line in list(self.lines):
                    if m := rx.search(line):
                        return m
                break
            time.sleep(0.02)
        raise RuntimeError(f'no output line matching {pattern!r} within {timeout:g} s '
                           f'(status {self.proc.poll()}); last lines:\n'
                           + '\n'.join(self.lines[-15:]))

    def stop(self, timeout: float = 20.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self._pump.join(5)
        return code


def node_pids(bringup: Proc, names=('plant', 'controller', 'recorder', 'fault_injector'),
              timeout: float = 30.0) -> dict[str, int]:
    """The pids of bringup's node processes, by executable name."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        found = {command_name(c): c for c in children(bringup.proc.pid)}
        if all(n in found for n in names):
            return {n: found[n] for n in names}
        time.sleep(0.1)
    raise RuntimeError(f'bringup node processes not found: {found}')


def sample_nodes(pids: dict[str, int]) -> dict[str, dict[str, float]]:
    """RSS [MiB] and CPU time [s] of each node now."""
    return {n: {'rss_mib': rss_mib(p), 'cpu_s': cpu_s(p)} for n, p in pids.items()}


# --- what the nodes print -----------------------------------------------------------------------
LOOP_RX = re.compile(
    r'loop: ([\d.]+) s of wall time for ([\d.]+) s \(real-time factor ([\d.nan]+)\); command '
    r'latency p50 ([\d.nan]+) ms, p99 ([\d.nan]+) ms, max ([\d.]+) ms over (\d+) command'
    r'(?:.*timer slipped (\d+) period)?')
MISSED_RX = re.compile(r'run complete at t = [\d.]+ s \((\d+) command\(s\) rejected, (\d+) '
                       r'period\(s\) missed\)')
PUBLISHED_RX = re.compile(r'\[(\w+)\] published: (.*)$', re.M)
RECORDED_RX = re.compile(r'closed bag .*?: \d+ messages \((.*)\)')
LAW_RX = re.compile(r'law step p50 ([\d.nan]+) us, p99 ([\d.nan]+) us, max ([\d.nan]+) us')


def law_step_figures(text: str) -> dict | None:
    """The controller's exit line: one law step in the running node, p50/p99/max [us]."""
    m = LAW_RX.search(text)
    return None if m is None else {'p50_us': float(m[1]), 'p99_us': float(m[2]),
                                   'max_us': float(m[3])}


def loop_figures(text: str) -> dict:
    """The plant's loop line (and missed count) as numbers."""
    m = LOOP_RX.search(text)
    if m is None:
        raise RuntimeError('the plant printed no loop line')
    out = {'wall_s': float(m[1]), 'sim_s': float(m[2]), 'real_time_factor': float(m[3]),
           'latency_p50_ms': float(m[4]), 'latency_p99_ms': float(m[5]),
           'latency_max_ms': float(m[6]), 'commands': int(m[7])}
    if m[8] is not None:
        out['timer_slipped_periods'] = int(m[8])
    if mm := MISSED_RX.search(text):
        out['rejected_commands'], out['missed_periods'] = int(mm[1]), int(mm[2])
    return out


def counts(text: str) -> tuple[dict[str, int], dict[str, int]]:
    """(published per topic, summed over the nodes; recorded per topic by the recorder)."""
    published: dict[str, int] = {}
    for m in PUBLISHED_RX.finditer(text):
        for item in m[2].split(', '):
            topic, n = item.rsplit(' ', 1)
            published[topic] = published.get(topic, 0) + int(n)
    recorded = {}
    if m := RECORDED_RX.search(text):
        for item in m[1].split(', '):
            topic, n = item.rsplit(' ', 1)
            recorded[topic] = int(n)
    return published, recorded
