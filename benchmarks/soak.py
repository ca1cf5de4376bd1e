"""Soak (issue 6, item 5): the whole system in realtime at 1 kHz for --minutes (10), sampling
each node's resident size and the loop's queue figures over time; pass/fail at the end.

    bash scripts/soak.sh [--minutes 10] [--every 10] [--params-file config/tuned.yaml]

Every --every seconds it prints, per node, the resident size (VmRSS), and from /diagnostics
the plant's command latency over the last second (mean, max: a queue that grows anywhere in
the loop makes it grow), its missed and slipped periods, and the controller's unpaired halves
(pending_halves). Pass when: every node's resident size at the end is within 5 % of its size
after the first minute (the warm-up: imports, DDS buffers, the first bag chunks); the latency
does not grow (median of the per-second mean over the last third <= 1.5 x that over the first
third + 0.5 ms); pending_halves stays bounded (<= its limit, MAX_UNPAIRED); and the recorder
lost nothing (published against recorded per topic).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from benchmarks.system import (CONFIG, Proc, counts, loop_figures, node_env, node_pids,
                               sample_nodes, with_joints, write_params)
from benchmarks.procs import conditions

RSS_LIMIT_PERCENT = 5.0
WARM_UP_S = 60.0


class DiagnosticsListener:
    """/diagnostics in a thread of this process: the latest values of each status."""

    def __init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.latest: dict[str, dict[str, str]] = {}
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('soak', context=self.context)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on, 50)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on(self, msg) -> None:
        for status in msg.status:
            self.latest[status.name] = {kv.key: kv.value for kv in status.values}

    def _spin(self) -> None:
        while not self._stop:
            self.executor.spin_once(timeout_sec=0.1)

    def value(self, status: str, key: str) -> float:
        try:
            return float(self.latest[status][key])
        except (KeyError, ValueError):
            return float('nan')

    def close(self) -> None:
        import rclpy
        self._stop = True
        self._thread.join(2)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='soak', description=__doc__.splitlines()[0])
    ap.add_argument('--minutes', type=float, default=10.0)
    ap.add_argument('--every', type=float, default=10.0, help='sampling period [s]')
    ap.add_argument('--params-file', type=Path, default=CONFIG / 'tuned.yaml')
    ap.add_argument('--warm-up', type=float, default=WARM_UP_S,
                    help=f'RSS reference time [s] (default {WARM_UP_S:g})')
    args = ap.parse_args(argv)
    seconds = args.minutes * 60.0
    if seconds < 2 * args.warm_up or args.every <= 0:
        print(f'soak: --minutes must be at least twice the warm-up ({args.warm_up:g} s) and '
              '--every > 0', file=sys.stderr)
        return 2
    if not args.params_file.is_file():
        print(f'soak: params file {args.params_file} not found', file=sys.stderr)
        return 2
    print(f'soak: {args.minutes:g} min realtime at 1 kHz, {args.params_file.name}, sampling '
          f'every {args.every:g} s; {conditions()}', flush=True)
    with tempfile.TemporaryDirectory(prefix='rlfj_soak_') as tmp:
        workdir = Path(tmp)
        params = write_params(with_joints(args.params_file, 1, plant={
            'mode': 'realtime', 'duration_s': seconds}), workdir / 'soak.yaml')
        bag = workdir / 'bag'
        env = node_env(workdir)
        listener = DiagnosticsListener()
        bringup = Proc(['bringup', '--params-file', str(params), '--bag', str(bag),
                        '--fail', 'none', '--timeout', str(seconds * 3 + 120)], env)
        rows = []
        try:
            pids = node_pids(bringup)
            bringup.wait_for(r'starting at t = 0', 120)
            t0 = time.monotonic()
            print(f"{'t_s':>6} " + ' '.join(f'{n + "_MiB":>16}' for n in pids)
                  + f"{'lat_mean_ms':>12}{'lat_max_ms':>11}{'missed':>8}{'slipped':>8}"
                  f"{'pending':>8}{'load1':>7}", flush=True)
            k = 1
            while bringup.proc.poll() is None and k * args.every <= seconds:
                time.sleep(max(0.0, t0 + k * args.every - time.monotonic()))
                at = time.monotonic() - t0
                nodes = sample_nodes(pids)
                row = {'t_s': at, 'rss': {n: v['rss_mib'] for n, v in nodes.items()},
                       'lat_mean_ms': listener.value('plant', 'period_latency_mean_ms'),
                       'lat_max_ms': listener.value('plant', 'period_latency_max_ms'),
                       'missed': listener.value('plant', 'missed_periods'),
                       'slipped': listener.value('plant', 'slipped_periods'),
                       'pending': listener.value('controller', 'pending_halves'),
                       'load1': os.getloadavg()[0]}
                rows.append(row)
                print(f"{at:6.0f} " + ' '.join(f'{row["rss"][n]:16.1f}' for n in pids)
                      + f"{row['lat_mean_ms']:12.3f}{row['lat_max_ms']:11.3f}"
                      f"{row['missed']:8.0f}{row['slipped']:8.0f}{row['pending']:8.0f}"
                      f"{row['load1']:7.2f}", flush=True)
                k += 1
            bringup.proc.wait(seconds * 3 + 180)
        finally:
            bringup.stop(60)
            listener.close()
        text = bringup.text()
    return verdict(rows, text, args.warm_up)


def verdict(rows: list[dict], text: str, warm_up_s: float) -> int:
    """Print pass/fail of each criterion; exit status 0 when all pass."""
    from rlfj_control.nodes.controller import MAX_UNPAIRED

    checks = []
    warm = [r for r in rows if r['t_s'] >= warm_up_s - 1.0]
    if len(warm) < 2:
        print('soak: too few samples after the warm-up to judge', file=sys.stderr)
        return 1
    for node in warm[0]['rss']:
        r0, r1 = warm[0]['rss'][node], warm[-1]['rss'][node]
        peak = max(r['rss'][node] for r in warm)
        growth = 100.0 * (peak - r0) / r0
        checks.append((f'{node}: RSS {r0:.1f} MiB at {warm[0]["t_s"]:.0f} s -> {r1:.1f} MiB at '
                       f'{warm[-1]["t_s"]:.0f} s (peak {peak:.1f}), growth {growth:+.2f} % '
                       f'<= {RSS_LIMIT_PERCENT:g} %', growth <= RSS_LIMIT_PERCENT))
    third = max(1, len(warm) // 3)
    first = np.nanmedian([r['lat_mean_ms'] for r in warm[:third]])
    last = np.nanmedian([r['lat_mean_ms'] for r in warm[-third:]])
    checks.append((f'command latency (per-second mean): median {first:.3f} ms in the first '
                   f'third, {last:.3f} ms in the last third: no growth', bool(
                       last <= 1.5 * first + 0.5)))
    pending = np.nanmax([r['pending'] for r in rows])
    checks.append((f'controller pending halves: max {pending:.0f} (bounded by {MAX_UNPAIRED})',
                   bool(pending <= MAX_UNPAIRED)))
    published, recorded = counts(text)
    lost = {t: published.get(t, 0) - n for t, n in recorded.items()
            if published.get(t, 0) != n}
    checks.append((f'recorder: {sum(recorded.values())} messages recorded, lost per topic '
                   f'{lost or "none"}', not lost))
    try:
        loop = loop_figures(text)
        print(f"soak: plant {loop['sim_s']:g} s in {loop['wall_s']:.1f} s; latency p50 "
              f"{loop['latency_p50_ms']:.3f} ms, p99 {loop['latency_p99_ms']:.3f} ms, max "
              f"{loop['latency_max_ms']:.3f} ms; missed {loop.get('missed_periods')}, "
              f"slipped {loop.get('timer_slipped_periods')} period(s) (not judged here: "
              'benchmarks.run)')
    except RuntimeError as exc:
        checks.append((f'plant loop figures: {exc}', False))
    for what, ok in checks:
        print(f"soak: {'PASS' if ok else 'FAIL'}  {what}")
    ok = all(ok for _, ok in checks)
    print(f"soak: {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
