"""The benchmark of issue 5: loop rate, latency, lockstep speed, controller cost, recorder loss,
memory; every figure printed with its conditions and target, and written as JSON.

    bash scripts/benchmark.sh [--seconds 60] [--json FILE] [--only floor,law,lockstep,realtime]

1. floor: a bare rclpy ping-pong between two processes (benchmarks.pingpong), at 1 kHz and in
   lockstep, with the nodes' executor and transports and with rclpy's defaults: the floor of
   Python over DDS here; every latency below is also given as a ratio to it. Before it, the
   cost of a wake-up: one serialize_message timed hot and right after 0.1 ms and 1 ms idle.
2. law: one step of the controller's law in-process, n = 1 and n = 7, for config/tuned.yaml's
   law and the paper's ('zero'), with a profile of where the time goes (pyinstrument).
3. lockstep: plant + controller processes, 1 ms step, 10 s of simulated time: the real-time
   factor for the paper's single link, n = 2 and n = 7 joints ('single_link' joints), and
   tuned.yaml's law at n = 1.
4. realtime: the whole system (bringup: recorder, controller, fault injector, plant) in
   realtime at 1 kHz for --seconds (60): latency from the plant publishing a sample to the
   plant receiving the command that answers it (the plant's own histogram), missed periods
   (the plant's counters and the bag's stamps), recorder loss (published against recorded per
   topic), resident size of each node at 10 s and at the end, and one law step as the running
   controller times it. Run for tuned.yaml (the main command's configuration) and paper.yaml
   (the paper's 'zero' law).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.system import (CONFIG, ROOT, Proc, counts, law_step_figures, loop_figures,
                               node_env, node_pids, sample_nodes, with_joints, write_params)
from benchmarks.procs import conditions
from rlfj_control.nodes.common import DEFAULT_WAIT, WAIT_ENV


def wait_text() -> str:
    """How the plant and the controller wait in this run (RLFJ_WAIT)."""
    return os.environ.get(WAIT_ENV, DEFAULT_WAIT)


TARGETS = {
    'realtime_latency_p99_ms': 1.0,
    'realtime_missed_percent': 0.1,
    'lockstep_real_time_factor': 3.0,
    'law_step_us_n1': 30.0,
    'law_step_us_n7': 100.0,
    'recorder_lost': 0,
    'rss_growth_percent': 5.0,
}

RESULTS: list[dict] = []
FLOOR: dict = {}
LAW_COST: dict = {}     # (label, joints) -> (law step, plant RK4 step) medians [us], section 2


def figure(name: str, value, unit: str, conditions_: dict, target: str = '',
           passed: bool | None = None, **extra) -> dict:
    """Print one figure with its conditions (and ratio to the floor), keep it for the JSON."""
    rec = {'figure': name, 'value': value, 'unit': unit, 'conditions': conditions_,
           'target': target, 'passed': passed, **extra}
    RESULTS.append(rec)
    verdict = '' if passed is None else ('  PASS' if passed else '  MISS')
    text = f'{value:.4g}' if isinstance(value, float) else str(value)
    ratio = f"  ({extra['ratio_to_floor']:.2f} x floor)" if 'ratio_to_floor' in extra else ''
    tgt = f'  [target {target}]' if target else ''
    cond = ', '.join(f'{k} {v}' for k, v in conditions_.items() if k != 'load')
    shown = f"      ({cond}; load {conditions_.get('load', load_text())})" \
        if cond != _LAST_CONDITIONS[0] else ''
    _LAST_CONDITIONS[0] = cond
    tail = f'\n{shown}' if shown else ''
    print(f'  {name:<44} {text:>10} {unit:<6}{ratio}{tgt}{verdict}{tail}', flush=True)
    return rec


_LAST_CONDITIONS = ['']       # a figure's conditions are printed when they change


def load_text() -> str:
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


# --- 1. floor ------------------------------------------------------------------------------
def pingpong(workdir: Path, executor: str, transport: str, mode: str, seconds: float,
             messages: str = 'bare') -> dict:
    env = node_env(workdir) if transport == 'shm' else dict(node_env(workdir))
    if transport == 'udp':
        env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    argv = [sys.executable, '-m', 'benchmarks.pingpong']
    echo = Proc(argv + ['echo', '--executor', executor, '--messages', messages], env)
    ping = Proc(argv + ['ping', '--executor', executor, '--mode', mode, '--seconds',
                        str(seconds), '--messages', messages], env)
    try:
        ping.proc.wait(seconds + 90)
    finally:
        ping.stop()
        echo.stop()
    line = [ln for ln in ping.lines if ln.startswith('{')]
    if not line:
        raise RuntimeError('ping-pong gave no result:\n' + ping.text() + echo.text())
    return json.loads(line[-1])


def wake_cost(samples: int = 2000) -> dict[str, float]:
    """Median time [us] of serializing the plant's JointState right after the process was
    busy for 1 ms ('hot'), slept 0.1 ms, or slept 1 ms: what a wake-up from an idle period
    costs the first piece of work after it, here (every node wakes like that per message)."""
    from rclpy.serialization import serialize_message

    from rlfj_control.nodes.wire import joint_state

    msg = joint_state(0, ['joint1'], [1.0], [0.0], [0.0])
    out = {}
    for label, idle_s in (('hot', 0.0), ('after 0.1 ms idle', 1e-4), ('after 1 ms idle', 1e-3)):
        times = np.empty(samples)
        for k in range(samples):
            if idle_s:
                time.sleep(idle_s)
            else:
                until = time.perf_counter() + 1e-3
                while time.perf_counter() < until:
                    pass
            t0 = time.perf_counter()
            serialize_message(msg)
            times[k] = time.perf_counter() - t0
        out[label] = float(np.median(times)) * 1e6
    return out


def run_floor(workdir: Path, seconds: float) -> None:
    print(f'\n[1] floor: bare rclpy ping-pong between two processes (load {load_text()})')
    for label, us in wake_cost().items():
        figure(f'floor_wake_cost_us[{label}]', us, 'us',
               {'work': 'serialize_message(JointState, 1 joint), median of 2000',
                'cores': os.cpu_count(), 'load': load_text()})
    for executor, transport in (('single', 'udp'), ('events', 'shm')):
        cond = {'executor': executor, 'transport': transport + (
            ' (rmw_fastrtps LOCALHOST default)' if transport == 'udp' else
            ' (bringup\'s profile)'), 'msg': 'JointState -> MotorCommand', 'joints': 1}
        r = pingpong(workdir, executor, transport, 'rate', seconds)
        c = {**cond, 'rate_hz': 1000, 'samples': r['sent'], 'answered': r['answered'],
             'load': load_text()}
        figure(f'floor_rtt_p50_ms[{executor},{transport}]', r['rtt_p50_ms'], 'ms', c)
        figure(f'floor_rtt_p99_ms[{executor},{transport}]', r['rtt_p99_ms'], 'ms', c)
        figure(f'floor_rtt_max_ms[{executor},{transport}]', r['rtt_max_ms'], 'ms', c)
        figure(f'floor_late_percent[{executor},{transport}]', r['late_percent'], '%', c)
        for key, text in (('reader', 'to one sleeping reader'), ('none', 'to no reader')):
            figure(f'floor_publish_us[{executor},{transport},{text}]',
                   r[f'publish_{key}_p50_us'], 'us', {**c, 'statistic': 'median'})
        FLOOR[(executor, transport)] = r
        r = pingpong(workdir, executor, transport, 'lockstep', min(seconds, 5.0))
        figure(f'floor_lockstep_round_trips_per_s[{executor},{transport}]',
               r['round_trips_per_s'], '1/s', {**cond, 'seconds': round(r['wall_s'], 2),
                                               'load': load_text()},
               lockstep_rtf_cap=r['round_trips_per_s'] / 1000.0)
        FLOOR[(executor, transport, 'lockstep')] = r
    # the floor of the system's own messages per sample (two JointStates and a /clock out,
    # a MotorCommand and a ControllerState back), without the nodes' work: what lockstep allows
    r = pingpong(workdir, 'events', 'shm', 'lockstep', min(seconds, 5.0), 'system')
    figure('floor_lockstep_round_trips_per_s[events,shm,system messages]',
           r['round_trips_per_s'], '1/s',
           {'executor': 'events', 'transport': 'shm (bringup\'s profile)', 'joints': 1,
            'msg': 'JointState x2 + Clock -> MotorCommand + ControllerState',
            'seconds': round(r['wall_s'], 2), 'load': load_text()},
           lockstep_rtf_cap=r['round_trips_per_s'] / 1000.0)
    FLOOR[('events', 'shm', 'lockstep', 'system')] = r


def ratio(value_ms: float, key: str) -> dict:
    f = FLOOR.get(('events', 'shm'))
    if not f:
        return {}
    return {'ratio_to_floor': value_ms / f[key], 'floor_ms': f[key]}


# --- 2. law --------------------------------------------------------------------------------
def law_steps(config: Path, n: int, steps: int):
    """Closed loop in-process (plant and law, no ROS): the time of each law step [s]."""
    from rlfj_control.core.config import node_params
    from rlfj_control.core.law import make_law
    from rlfj_sim.plant import Plant

    data = with_joints(config, n)
    path = write_params(data, Path(tempfile.mkdtemp(prefix='rlfj_bench_')) / 'p.yaml')
    plant = Plant.from_params(node_params(path, 'plant'))
    law = make_law(node_params(path, 'controller'))
    times = np.empty((steps, 2))
    for k in range(steps):
        q, dq, qm1, dqm1, qm2, dqm2 = plant.blocks()
        t0 = time.perf_counter()
        out = law.step(plant.t, q, dq, qm1, dqm1, qm2, dqm2)
        t1 = time.perf_counter()
        plant.step(*out.u_m)
        times[k] = t1 - t0, time.perf_counter() - t1
    return times, law, plant


def profile_law(law, plant, steps: int, top: int = 8) -> list[dict]:
    """Where one law step's time goes: self time per function (pyinstrument), the top ones."""
    from pyinstrument import Profiler

    q, dq, qm1, dqm1, qm2, dqm2 = plant.blocks()
    profiler = Profiler(interval=0.0001)
    profiler.start()
    for k in range(steps):
        law.step(plant.t + k * 1e-3, q, dq, qm1, dqm1, qm2, dqm2)
    session = profiler.stop()
    selfs: dict[str, float] = {}

    def walk(frame) -> None:          # '[self]' and the like are pyinstrument's own frames
        if not frame.function.startswith('['):
            key = f'{frame.function} ({Path(frame.file_path or "?").name}:{frame.line_no})'
            selfs[key] = selfs.get(key, 0.0) + frame.total_self_time
        for child in frame.children:
            walk(child)
    walk(session.root_frame())
    total = sum(selfs.values()) or 1.0
    return [{'function': k, 'share': v / total, 'us_per_step': v / steps * 1e6}
            for k, v in sorted(selfs.items(), key=lambda kv: -kv[1])[:top]]


def run_law(steps: int) -> None:
    print(f'\n[2] law: one step in-process (load {load_text()})')
    for label, config in (('tuned', CONFIG / 'tuned.yaml'), ('paper', CONFIG / 'paper.yaml')):
        for n in (1, 7):
            times, law, plant = law_steps(config, n, steps)
            us = times[steps // 10:, 0] * 1e6          # without the first (warm-up) steps
            plant_us = float(np.median(times[steps // 10:, 1]) * 1e6)
            target = TARGETS[f'law_step_us_n{n}']
            cond = {'config': config.name, 'law': type(law).__name__, 'joints': n,
                    'steps': len(us), 'closed loop with the plant': 'yes',
                    'load': load_text()}
            med = float(np.median(us))
            LAW_COST[(label, n)] = (med, plant_us)
            figure(f'law_step_median_us[{label},n={n}]', med, 'us', cond, f'<= {target:g} us',
                   med <= target, p99_us=float(np.percentile(us, 99)),
                   mean_us=float(us.mean()), plant_step_median_us=plant_us)
            print(f'      p99 {np.percentile(us, 99):.1f} us; the plant\'s RK4 step (rlfj_sim/'
                  f'plant.py, same loop): median {plant_us:.1f} us')
            prof = profile_law(law, plant, min(steps, 1000))
            RESULTS[-1]['profile'] = prof
            print('      where the time goes (pyinstrument, self time; us per step under the '
                  'profiler):')
            for p in prof:
                print(f"        {p['share'] * 100:5.1f} %  {p['us_per_step']:8.1f} us  "
                      f"{p['function']}")


# --- 3. lockstep ---------------------------------------------------------------------------
def lockstep_run(workdir: Path, config: Path, n: int, seconds: float,
                 wait: str | None = None) -> dict:
    data = with_joints(config, n, plant={'mode': 'lockstep', 'duration_s': float(seconds),
                                         'start_subscribers': 1},
                       controller={'watchdog_s': 1.0})
    params = write_params(data, workdir / f'lockstep_{config.stem}_{n}.yaml')
    env = node_env(workdir, wait=wait)
    argv = ['--ros-args', '--params-file', str(params)]
    controller = Proc(['controller', *argv], env)
    plant = Proc(['plant', *argv], env)
    try:
        plant.wait_for(r'loop: ', seconds * 60 + 120)
        plant.proc.wait(30)
    finally:
        plant.stop()
        controller.stop()
    return loop_figures(plant.text())


def run_lockstep(workdir: Path, seconds: float) -> None:
    print(f'\n[3] lockstep: plant + controller processes, 1 ms step (load {load_text()})')
    target = TARGETS['lockstep_real_time_factor']
    cap = FLOOR.get(('events', 'shm', 'lockstep'), {}).get('round_trips_per_s')
    system_cap = FLOOR.get(('events', 'shm', 'lockstep', 'system'), {}).get('round_trips_per_s')
    other = 'block' if wait_text() == 'poll' else 'poll'
    for label, config, n, wait in (('paper', CONFIG / 'paper.yaml', 1, None),
                                   ('paper', CONFIG / 'paper.yaml', 2, None),
                                   ('paper', CONFIG / 'paper.yaml', 7, None),
                                   ('tuned', CONFIG / 'tuned.yaml', 1, None),
                                   ('paper', CONFIG / 'paper.yaml', 1, other)):
        r = lockstep_run(workdir, config, n, seconds, wait)
        if wait is not None:
            label = f'{label},wait {wait}'     # for comparison: the other wait mode
        cond = {'config': config.name, 'model': 'single_link', 'joints': n,
                'simulated_s': r['sim_s'], 'wall_s': r['wall_s'], 'executor': 'events',
                'transport': 'shm', 'wait': wait or wait_text(), 'recorder': 'no',
                'load': load_text()}
        extra = {'latency_p50_ms': r['latency_p50_ms'], 'latency_p99_ms': r['latency_p99_ms']}
        if cap:
            extra['floor_cap_rtf'] = cap / 1000.0
        work = LAW_COST.get((label, n)) if wait is None else None
        if system_cap:
            extra['system_messages_cap_rtf'] = system_cap / 1000.0
            if work:       # the loop is sequential: messages, then the law, then the plant
                extra['system_messages_and_work_cap_rtf'] = 1e3 / (1e6 / system_cap + sum(work))
        figure(f'lockstep_real_time_factor[{label},n={n}]', r['real_time_factor'], 'x', cond,
               f'>= {target:g} (paper, n=1)' if (label, n) == ('paper', 1) else '',
               r['real_time_factor'] >= target if (label, n) == ('paper', 1) else None,
               **extra)
        if cap:
            print(f'      the bare ping-pong allows at most {cap / 1000.0:.2f} x; step = round '
                  f"trip p50 {r['latency_p50_ms']:.3f} ms + the plant's own work")
        if system_cap:
            print(f"      the system's messages without its work allow at most "
                  f'{system_cap / 1000.0:.2f} x ({1e6 / system_cap:.0f} us a step; this run '
                  f"{1e3 * r['wall_s'] / r['sim_s']:.0f} us)")
        if system_cap and work:
            print(f"      with the law ({work[0]:.0f} us) and the plant's RK4 step "
                  f'({work[1]:.0f} us) of section [2] on top, at most '
                  f"{extra['system_messages_and_work_cap_rtf']:.2f} x")


# --- 4. realtime ---------------------------------------------------------------------------
def bag_missed(bag: Path, dt: float) -> dict:
    """Missed periods by the bag's stamps: samples without the command answering them, and
    periods the plant skipped (its receive times in the bag span more periods than samples)."""
    from rlfj_control.bag.reader import read_bag

    data = read_bag(bag, require=('/joint_states', '/motor_commands'))
    js = data.joint_states
    answered = set(np.round(data.motor_commands.stamp / dt).astype(int))
    ks = np.round(js.stamp / dt).astype(int)
    unanswered = int(sum(1 for k in ks if k not in answered))
    span = float(js.log_time[-1] - js.log_time[0])
    skipped = max(0, int(round(span / dt)) + 1 - len(ks))
    return {'samples': int(len(ks)), 'unanswered': unanswered, 'wall_span_s': span,
            'skipped_periods': skipped, 'bag_counts': data.counts}


def realtime_run(workdir: Path, label: str, config: Path, seconds: float,
                 rss_at: float = 10.0) -> None:
    dt = 1e-3
    data = with_joints(config, 1, plant={'mode': 'realtime', 'duration_s': float(seconds)})
    params = write_params(data, workdir / f'realtime_{label}.yaml')
    bag = workdir / f'bag_realtime_{label}'
    env = node_env(workdir)
    bringup = Proc(['bringup', '--params-file', str(params), '--bag', str(bag),
                    '--fail', f'joint1:2@{seconds / 2:g}'], env)
    samples = {}
    try:
        pids = node_pids(bringup)
        bringup.wait_for(r'starting at t = 0', 120)
        t0 = time.monotonic()
        first = sample_nodes(pids)
        for at in sorted({min(rss_at, seconds - 1.0), seconds - 0.5}):
            time.sleep(max(0.0, t0 + at - time.monotonic()))
            samples[at] = sample_nodes(pids)
        bringup.proc.wait(seconds * 3 + 120)
    finally:
        bringup.stop(60)
    text = bringup.text()
    loop = loop_figures(text)
    published, recorded = counts(text)
    missed = bag_missed(bag, dt)
    load = load_text()
    ats = sorted(samples)
    wall = ats[-1]
    cpu = {n: (samples[wall][n]['cpu_s'] - first[n]['cpu_s']) / wall for n in pids}
    cond = {'config': config.name, 'mode': 'realtime', 'rate_hz': 1000, 'joints': 1,
            'seconds': seconds, 'executor': 'events', 'transport': 'shm', 'wait': wait_text(),
            'nodes': 'plant, controller, fault_injector, recorder (every topic)',
            'cpu_cores_used': {n: round(c, 2) for n, c in cpu.items()}, 'load': load}
    print(f"      plant: {loop['commands']} commands, {loop.get('missed_periods')} missed, "
          f"{loop.get('timer_slipped_periods')} slipped; wall {loop['wall_s']:.2f} s for "
          f"{loop['sim_s']:g} s")
    t = TARGETS['realtime_latency_p99_ms']
    figure(f'realtime_latency_p99_ms[{label}]', loop['latency_p99_ms'], 'ms', cond,
           f'<= {t:g} ms', loop['latency_p99_ms'] <= t,
           p50_ms=loop['latency_p50_ms'], max_ms=loop['latency_max_ms'],
           **ratio(loop['latency_p99_ms'], 'rtt_p99_ms'))
    figure(f'realtime_latency_p50_ms[{label}]', loop['latency_p50_ms'], 'ms', cond,
           **ratio(loop['latency_p50_ms'], 'rtt_p50_ms'))
    periods = int(round(loop['sim_s'] / dt))
    expected = periods + loop.get('timer_slipped_periods', 0)
    node_missed = loop.get('missed_periods', 0) + loop.get('timer_slipped_periods', 0)
    t = TARGETS['realtime_missed_percent']
    pct = 100.0 * node_missed / max(expected, 1)
    figure(f'realtime_missed_percent[{label}] (nodes)', pct, '%', cond, f'<= {t:g} %',
           pct <= t, unanswered_in_time=loop.get('missed_periods'),
           timer_slipped=loop.get('timer_slipped_periods'), wall_periods=expected)
    bag_pct = 100.0 * (missed['unanswered'] + missed['skipped_periods']) / max(
        missed['samples'] + missed['skipped_periods'], 1)
    figure(f'realtime_missed_percent[{label}] (bag stamps)', bag_pct, '%', cond, f'<= {t:g} %',
           bag_pct <= t, unanswered=missed['unanswered'],
           skipped_periods=missed['skipped_periods'], samples=missed['samples'])
    law = law_step_figures(text)
    if law is not None:      # the law's cost inside the running controller, next to the loop
        figure(f'realtime_law_step_p50_us[{label}] (in the node)', law['p50_us'], 'us', cond)
        figure(f'realtime_law_step_p99_us[{label}] (in the node)', law['p99_us'], 'us', cond,
               max_us=law['max_us'])
    lost = {tp: published.get(tp, 0) - recorded.get(tp, 0) for tp in recorded}
    total_lost = sum(lost.values())
    figure(f'recorder_lost_messages[{label}]', total_lost, 'msgs', cond, '0', total_lost == 0,
           published=published, recorded=recorded, lost_per_topic=lost,
           bag_counts=missed['bag_counts'])
    for n in pids:
        r0, r1 = samples[ats[0]][n]['rss_mib'], samples[ats[-1]][n]['rss_mib']
        growth = 100.0 * (r1 - r0) / r0
        t = TARGETS['rss_growth_percent']
        figure(f'rss_growth_percent[{label},{n}]', growth, '%',
               {**cond, f'rss_at_{ats[0]:g}s_mib': round(r0, 1),
                f'rss_at_{ats[-1]:g}s_mib': round(r1, 1)}, f'<= {t:g} %', growth <= t)


def run_realtime(workdir: Path, seconds: float) -> None:
    print(f'\n[4] realtime at 1 kHz, whole system, {seconds:g} s (load {load_text()})')
    for label, config in (('tuned', CONFIG / 'tuned.yaml'), ('paper', CONFIG / 'paper.yaml')):
        realtime_run(workdir, label, config, seconds)


SECTIONS = ('floor', 'law', 'lockstep', 'realtime')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='benchmark', description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=60.0,
                    help='realtime run length per configuration [s] (default 60)')
    ap.add_argument('--lockstep-seconds', type=float, default=10.0,
                    help='simulated time of each lockstep run [s] (default 10)')
    ap.add_argument('--floor-seconds', type=float, default=10.0,
                    help='1 kHz ping-pong length [s] (default 10)')
    ap.add_argument('--law-steps', type=int, default=3000)
    ap.add_argument('--only', default=','.join(SECTIONS),
                    help=f"comma-separated sections (default all: {','.join(SECTIONS)})")
    ap.add_argument('--json', type=Path, default=None,
                    help='JSON output (default bags/benchmark_<UTC time>.json)')
    args = ap.parse_args(argv)
    only = [s.strip() for s in args.only.split(',') if s.strip()]
    bad = [s for s in only if s not in SECTIONS]
    if bad or args.seconds < 12:
        print(f'benchmark: unknown section(s) {bad}' if bad else
              'benchmark: --seconds must be at least 12 (RSS is sampled at 10 s)',
              file=sys.stderr)
        return 2
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y%m%dT%H%M%SZ')
    out = args.json or ROOT / 'bags' / f'benchmark_{stamp}.json'
    cond = conditions()
    print(f'benchmark {stamp}: {cond}')
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix='rlfj_bench_') as tmp:
        workdir = Path(tmp)
        if 'floor' in only:
            run_floor(workdir, args.floor_seconds)
        if 'law' in only:
            run_law(args.law_steps)
        if 'lockstep' in only:
            run_lockstep(workdir, args.lockstep_seconds)
        if 'realtime' in only:
            run_realtime(workdir, args.seconds)
    judged = [r for r in RESULTS if r['passed'] is not None]
    missed = [r['figure'] for r in judged if not r['passed']]
    print(f'\n{len(judged) - len(missed)} of {len(judged)} targets met'
          + (f"; missed: {', '.join(missed)}" if missed else '')
          + f' ({time.monotonic() - t0:.0f} s, load at the end {load_text()})')
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({'started': stamp, 'conditions': cond, 'targets': TARGETS,
                               'figures': RESULTS}, indent=1, default=str))
    print(f'JSON: {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
