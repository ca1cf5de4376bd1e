"""Offline (no ROS) closed-loop simulation: the plant and the law in one process.

Runs the same :class:`~rlfj_sim.plant.Plant` and :func:`~rlfj_control.core.law.make_law` law in
the same order as the lockstep ROS loop (apply due faults, sample the state, compute the law,
hold the command for one period), so the two agree to rounding.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from rlfj_control.core.config import node_params
from rlfj_control.core.law import make_law
from rlfj_control.core.metrics import format_summary, scenario_summary
from rlfj_control.core.params import ParameterError
from rlfj_control.core.timebase import from_ns, to_ns

from .plant import FaultAction, Plant


@dataclass
class Trace:
    """A run, one row per sample k (t = k dt, k = 0..N)."""

    joints: list
    t: np.ndarray          # (N+1,) [s]
    x: np.ndarray          # (N+1, 6n): q, dq, q_m1, dq_m1, q_m2, dq_m2
    applied: np.ndarray    # (N+1, 2, n): torque applied over the period ending at t_k [N m]
    command: np.ndarray    # (N+1, 2, n): u_m1, u_m2 answering sample k [N m]
    e_L: np.ndarray        # (N+1, n) [rad]
    faults: list = field(default_factory=list)   # FaultAction, as applied

    def q(self) -> np.ndarray:
        n = len(self.joints)
        return self.x[:, :n]


def simulate(plant_params: Mapping, controller_params: Mapping,
             faults: Sequence[FaultAction] = ()) -> Trace:
    """Run ``plant_params['duration_s']`` of simulated time in lockstep."""
    plant = Plant.from_params(plant_params)
    law = make_law(controller_params)
    for f in faults:
        plant.request_fault(f)
    n = plant.n
    steps = int(round(plant_params['duration_s'] / plant.dt))
    t = np.empty(steps + 1)
    x = np.empty((steps + 1, 6 * n))
    applied = np.empty((steps + 1, 2, n))
    command = np.empty((steps + 1, 2, n))
    e_L = np.empty((steps + 1, n))
    applied_faults = []
    for k in range(steps + 1):
        applied_faults += plant.apply_due_faults()
        t[k], x[k] = plant.t, plant.x
        applied[k] = plant.applied
        out = law.step(from_ns(to_ns(plant.t)), *plant.blocks())   # as stamped on the wire
        command[k] = out.u_m
        e_L[k] = out.e_L
        if k < steps:
            plant.step(out.u_m[0], out.u_m[1])
    return Trace(list(plant_params['joints']), t, x, applied, command, e_L, applied_faults)


def parse_fault(text: str, joints: Sequence[str]) -> FaultAction:
    """'JOINT:ACTUATOR@TIME' (e.g. joint1:2@3.0) as a failure request."""
    try:
        name, rest = text.split(':')
        actuator, at = rest.split('@')
        actuator, at = int(actuator), float(at)
    except ValueError:
        raise ValueError(f"fault {text!r}: expected JOINT:ACTUATOR@TIME, e.g. joint1:2@3.0")
    if name not in joints:
        raise ValueError(f"fault {text!r}: unknown joint {name!r}; joints: {', '.join(joints)}")
    if actuator not in (1, 2):
        raise ValueError(f'fault {text!r}: actuator must be 1 or 2')
    return FaultAction(at, list(joints).index(name), actuator, True, 'command line')


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: simulate a params file offline and print the scenario summary."""
    ap = argparse.ArgumentParser(prog='simulate', description=__doc__.splitlines()[0])
    ap.add_argument('--params-file', required=True, help='ROS 2 parameters YAML (config/*.yaml)')
    ap.add_argument('--fail', action='append', default=[], metavar='JOINT:ACTUATOR@TIME',
                    help='fail an actuator at a simulated time, e.g. joint1:2@3.0')
    args = ap.parse_args(argv)
    try:
        pp = node_params(args.params_file, 'plant')
        cp = node_params(args.params_file, 'controller')
        faults = [parse_fault(f, pp['joints']) for f in args.fail]
    except (ParameterError, ValueError) as exc:
        print(f'simulate: {exc}', file=sys.stderr)
        return 2
    trace = simulate(pp, cp, faults)
    fault_time = min((f.at_time for f in trace.faults), default=None)
    print(f'simulated {trace.t[-1]:g} s offline ({len(trace.t)} samples)')
    print(format_summary(scenario_summary(trace.t, trace.e_L, trace.applied[:, 0],
                                          trace.applied[:, 1], fault_time)))
    return 0 if np.all(np.isfinite(trace.x)) else 1


if __name__ == '__main__':
    sys.exit(main())
