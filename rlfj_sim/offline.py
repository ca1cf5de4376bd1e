"""Offline (no ROS) closed-loop simulation: the plant and the law in one process.

Runs the same :class:`~rlfj_sim.plant.Plant` and :func:`~rlfj_control.core.law.make_law` law in
the same order as the lockstep ROS loop (apply due faults, sample the state, compute the law,
hold the command for one period), so the two agree to rounding. :func:`lockstep` is that loop;
:func:`simulate` records it, and the batch simulator (:mod:`rlfj_sim.batch`) runs it over a
batch of plants and gains at once.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from rlfj_control.core.config import node_params
from rlfj_control.core.law import Gains, LawOutput, make_law
from rlfj_control.core.metrics import format_summary, scenario_summary
from rlfj_control.core.params import ParameterError
from rlfj_control.core.timebase import from_ns, to_ns

from .plant import FaultAction, Plant

Observer = Callable[[int, Plant, LawOutput], None]


@dataclass
class Trace:
    """A run, one row per sample k (t = k dt, k = 0..N); a batch run has the batch axes ...
    after the sample axis."""

    joints: list
    t: np.ndarray          # (N+1,) [s]
    x: np.ndarray          # (N+1, ..., 6n): q, dq, q_m1, dq_m1, q_m2, dq_m2
    applied: np.ndarray    # (N+1, ..., 2, n): torque applied over the period ending at t_k [N m]
    command: np.ndarray    # (N+1, ..., 2, n): u_m1, u_m2 answering sample k [N m]
    e_L: np.ndarray        # (N+1, ..., n) [rad]
    faults: list = field(default_factory=list)   # FaultAction, as applied

    def q(self) -> np.ndarray:
        n = len(self.joints)
        return self.x[..., :n]


def lockstep(plant: Plant, law, steps: int, observe: Observer) -> list[FaultAction]:
    """Samples k = 0..steps in the order of the lockstep ROS loop: apply the faults due,
    sample the state, compute the law at the time as stamped on the wire, ``observe(k, plant,
    out)``, hold the command for one period. Returns the faults as applied."""
    applied_faults = []
    for k in range(steps + 1):
        applied_faults += plant.apply_due_faults()
        out = law.step(from_ns(to_ns(plant.t)), *plant.blocks())
        observe(k, plant, out)
        if k < steps:
            plant.step(out.u_m[0], out.u_m[1])
    return applied_faults


def setup(plant_params: Mapping, controller_params: Mapping, faults: Sequence[FaultAction] = (),
          gains: Gains | None = None, batch_shape: tuple = ()):
    """(plant, law, steps) of a run: the plant of ``plant_params`` (model parameters may be
    arrays (..., n) of a batch of plants), the law of ``controller_params`` (``gains`` may
    replace its gains and epsilons by a batch), the state broadcast to ``batch_shape``."""
    plant = Plant.from_params(plant_params, batch_shape)
    law = make_law(controller_params, gains)
    for f in faults:
        plant.request_fault(f)
    return plant, law, int(round(plant_params['duration_s'] / plant.dt))


def simulate(plant_params: Mapping, controller_params: Mapping,
             faults: Sequence[FaultAction] = (), gains: Gains | None = None,
             batch_shape: tuple = ()) -> Trace:
    """Run ``plant_params['duration_s']`` of simulated time in lockstep and record it (one run,
    or a batch: see :func:`setup`)."""
    plant, law, steps = setup(plant_params, controller_params, faults, gains, batch_shape)
    shape = plant.x.shape[:-1]
    n = plant.n
    t = np.empty(steps + 1)
    x = np.empty((steps + 1, *shape, 6 * n))
    applied = np.empty((steps + 1, *shape, 2, n))
    command = np.empty((steps + 1, *shape, 2, n))
    e_L = np.empty((steps + 1, *shape, n))

    def record(k, plant, out):
        t[k], x[k] = plant.t, plant.x
        applied[k] = np.stack(plant.applied, axis=-2)
        command[k] = np.stack(out.u_m, axis=-2)
        e_L[k] = out.e_L

    applied_faults = lockstep(plant, law, steps, record)
    return Trace(list(plant_params['joints']), t, x, applied, command, e_L, applied_faults)


PAPER_FAILURE_S = 3.0         # the paper's Fig. 3: actuator 2 of every joint fails at 3 s


def paper_failure_text(actuator: int = 2) -> str:
    """The ``--fail`` text of the paper's Fig. 3 scenario, ``actuator`` of every joint failing
    at PAPER_FAILURE_S (1: the mirror case)."""
    return f'*:{actuator}@{PAPER_FAILURE_S:g}'


PAPER_FAILURE = paper_failure_text()


def paper_failure(joints: Sequence[str], actuator: int = 2) -> list[FaultAction]:
    """The paper's Fig. 3 scenario (:data:`PAPER_FAILURE`) for these joints; ``actuator`` 1
    fails the other actuator of every joint at the same time instead (the mirror case)."""
    return parse_faults(paper_failure_text(actuator), joints)


def parse_fault(text: str, joints: Sequence[str]) -> FaultAction:
    """'JOINT:ACTUATOR@TIME' (e.g. joint1:2@3.0) as a failure request."""
    name, actuator, at = _split_fault(text)
    if name not in joints:
        raise ValueError(f"fault {text!r}: unknown joint {name!r}; joints: {', '.join(joints)}")
    return FaultAction(at, list(joints).index(name), actuator, True, 'command line')


def parse_faults(text: str, joints: Sequence[str]) -> list[FaultAction]:
    """:func:`parse_fault`, where the joint '*' means every joint: '*:2@3.0' is the paper's
    Fig. 3 scenario for any number of joints (:func:`paper_failure`)."""
    name, actuator, at = _split_fault(text)
    if name != '*':
        return [parse_fault(text, joints)]
    return [FaultAction(at, j, actuator, True, 'command line') for j in range(len(joints))]


def _split_fault(text: str) -> tuple[str, int, float]:
    try:
        name, rest = text.split(':')
        actuator, at = rest.split('@')
        actuator, at = int(actuator), float(at)
    except ValueError:
        raise ValueError(f"fault {text!r}: expected JOINT:ACTUATOR@TIME, e.g. joint1:2@3.0 "
                         "('*' for every joint)")
    if actuator not in (1, 2):
        raise ValueError(f'fault {text!r}: actuator must be 1 or 2')
    return name, actuator, at


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: simulate a params file offline and print the scenario summary."""
    ap = argparse.ArgumentParser(prog='simulate', description=__doc__.splitlines()[0])
    ap.add_argument('--params-file', required=True, help='ROS 2 parameters YAML (config/*.yaml)')
    ap.add_argument('--fail', action='append', default=[], metavar='JOINT:ACTUATOR@TIME',
                    help="fail an actuator at a simulated time, e.g. joint1:2@3.0; the joint '*' "
                         "is every joint (*:2@3.0: the paper's Fig. 3); repeat for more")
    args = ap.parse_args(argv)
    try:
        pp = node_params(args.params_file, 'plant')
        cp = node_params(args.params_file, 'controller')
        faults = [a for f in args.fail for a in parse_faults(f, pp['joints'])]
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
