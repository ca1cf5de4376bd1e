"""What a run-time parameter change costs the controller node's sample: the wall time from a
sample's arrival to its command's publishing (pairing the two state messages, the law step,
taking a change into use and fading its step), and of the whole callback (with the work done
after the command is out: the law of a ramp's next step), before and after a change.

    python benchmarks/param_change_cost.py [--config config/tuned.yaml]
                                           [--set link_mass_kg=[1.02] ...] [--samples 2000]

The controller node runs in this process on the params file's closed loop: the offline plant
(2.1)-(2.3) in lockstep (rlfj_sim.offline.lockstep), its states handed to the node's two
subscription callbacks as the messages DDS would deliver, the node's command back to the plant.
No DDS in between, so the figure is the node's own work per sample. At sample ``--samples`` / 2
the change is set (``set_parameters``, as ``ros2 param set`` does); in 'model' mode a model
change then reaches the law in steps every 10 ms over model_change_ramp_s (core/transfer.py),
each step one law build, made between samples (core/transfer.py, LawChanges.prepare). Prints
p50, p99 and max of those times before the change, after it, and over the samples at which a
change or a ramp step came into use; the time of the parameter call (which builds the first
law); and where each law build ran; with the conditions (config, rate, joints, cores).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rclpy  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402

from rlfj_control.core.config import node_params  # noqa: E402
from rlfj_control.core.params import ParameterError  # noqa: E402
from rlfj_control.nodes import wire  # noqa: E402
from rlfj_control.nodes.controller import ControllerNode  # noqa: E402
from rlfj_sim.offline import lockstep  # noqa: E402
from rlfj_sim.param_change import parse_change  # noqa: E402
from rlfj_sim.plant import Plant  # noqa: E402


class NodeInTheLoop:
    """The controller node as a law of the lockstep loop: ``step`` hands the sample to its
    callbacks and returns its command. Kept per sample: the wall time until the command was
    published (what the plant waits for) and of the whole callback; the samples at which a
    change or a ramp's step came into use; each law build, with where it ran (on the sample
    path: before the command; between samples: after it, or in the parameter call)."""

    def __init__(self, node: ControllerNode, change: list[Parameter], change_at: int):
        self.node, self.change, self.change_at = node, change, change_at
        self.k = 0
        self.command_s: list[float] = []
        self.callback_s: list[float] = []
        self.switched: list[int] = []
        self.builds: list[tuple[int, str]] = []
        self.set_call_s = None
        self._started = self._sent = None
        changes, publish, before = node.changes, node.pub_cmd.publish, node.changes.before
        build = changes.build

        def counted(p, replaces):
            where = ('parameter call' if self._started is None else
                     'between samples' if self._sent is not None else 'sample path')
            self.builds.append((self.k, where))
            return build(p, replaces)

        def sent(msg):
            self._sent = time.perf_counter()
            publish(msg)

        def switching(t, running=True):
            what = before(t, running)
            if what is not None:
                self.switched.append(self.k)
            return what
        changes.build, node.pub_cmd.publish, changes.before = counted, sent, switching

    def step(self, t, q, dq, q_m1, dq_m1, q_m2, dq_m2):
        node = self.node
        if self.k == self.change_at:
            started = time.perf_counter()
            results = node.set_parameters(self.change)
            self.set_call_s = time.perf_counter() - started
            refused = [r.reason for r in results if not r.successful]
            if refused:
                raise SystemExit(f'param_change_cost: the change was refused: {refused}')
        ns = int(round(t * 1e9))
        links = wire.joint_state(ns, node.joints, q, dq, np.zeros_like(q))
        motors = wire.joint_state(ns, node.motors, np.concatenate((q_m1, q_m2)),
                                  np.concatenate((dq_m1, dq_m2)), np.zeros(2 * q.size))
        self._started, self._sent = time.perf_counter(), None
        node.on_links(links)
        node.on_motors(motors)
        done = time.perf_counter()
        self.command_s.append(self._sent - self._started)
        self.callback_s.append(done - self._started)
        self._started = None
        self.k += 1
        command = node._last[1]
        return SimpleNamespace(u_m=(np.asarray(command.u_m1, float),
                                    np.asarray(command.u_m2, float)))


def figures(times_s) -> str:
    us = 1e6 * np.asarray(times_s)
    return (f'p50 {np.percentile(us, 50):7.0f} us, p99 {np.percentile(us, 99):7.0f} us, '
            f'max {us.max():7.0f} us ({us.size} samples)')


def span(samples: list[int]) -> str:
    return f'{len(samples)}, at {samples[0]}..{samples[-1]}' if samples else 'none'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--config', default=str(ROOT / 'config' / 'tuned.yaml'))
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help='the controller parameter change (default link_mass_kg=[1.02])')
    ap.add_argument('--samples', type=int, default=2000)
    args = ap.parse_args(argv)
    items = args.set or ['link_mass_kg=[1.02]']
    try:
        change = [Parameter(k, value=v) for k, v in parse_change(items).items()]
    except ParameterError as exc:
        print(f'param_change_cost: {exc}', file=sys.stderr)
        return 2
    pp = node_params(args.config, 'plant')
    rclpy.init(args=['--ros-args', '--params-file', args.config, '--log-level', 'warn'],
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = ControllerNode()
        loop = NodeInTheLoop(node, change, args.samples // 2)
        plant = Plant.from_params(pp)
        lockstep(plant, loop, args.samples - 1, lambda k, plant, out: None)
        p = node.params
        print(f'param_change_cost: {args.config}, {p["law"]} ({p["derivative_mode"]}), '
              f'{len(node.joints)} joint(s), rate {p["rate_hz"]:g} Hz (period '
              f'{1e6 / p["rate_hz"]:.0f} us), {os.cpu_count()} cores, the node in-process on '
              f'the offline plant; change {", ".join(items)} at sample {loop.change_at}')
        k, cmd, whole = loop.change_at, loop.command_s, loop.callback_s
        print(f'  command out, before the change       {figures(cmd[10:k])}')
        print(f'  command out, after the change        {figures(cmd[k:])}')
        print(f'  command out, samples of a change     {figures([cmd[i] for i in loop.switched])}'
              f' (a change or a ramp step in use: {span(loop.switched)})')
        print(f'  whole callback, after the change     {figures(whole[k:])}')
        print(f'  the parameter call (set_parameters)  {1e6 * loop.set_call_s:7.0f} us')
        for where in ('parameter call', 'between samples', 'sample path'):
            at = [i for i, w in loop.builds if w == where]
            print(f'  law builds, {where + ":":17s}{span(at)}')
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
