"""What a run-time parameter change does to the closed loop, offline: ``python -m
rlfj_sim.param_change --params-file config/tuned.yaml --at 2.0 --set alpha_per_s=22``.

The controller node applies a valid change between two samples by building the law of the new
parameters; that law continues the old one's run (the start-up reference, the integral of e_L,
the measured acceleration: :meth:`~rlfj_control.core.law.ModelDerivativeLaw.continue_from`).
The step that the new gains make in the commands at that sample fades out over
``change_fade_s`` (:mod:`rlfj_control.core.transfer`; ``--set change_fade_s=0`` shows the step
itself). This runs the scenario of a params file with the law rebuilt at ``--at`` (the same
order of events as the lockstep ROS loop, :func:`rlfj_sim.offline.lockstep`) next to the run
without the change, and prints how far the commands and the error move. ``--fresh`` builds the
new law without taking over the run (a new start-up from that sample), for comparison.
``--steps N --over S`` sends the change as N equal steps over S seconds, as a script or a
slider would: ``--params-file config/tuned.yaml --set K1_Nm_per_rad=[10.2] --steps 1000 --over
1`` (one change a sample; their fades overlap, :mod:`rlfj_control.core.transfer`). In 'model'
mode the node sends a change of the model in steps itself (``model_change_ramp_s``; ``--set
model_change_ramp_s=0`` shows the change at once).
"""
from __future__ import annotations

import argparse
import sys
from typing import Mapping, Sequence

import numpy as np
import yaml

from rlfj_control.core.config import node_params
from rlfj_control.core.law import ModelDerivativeLaw, make_law
from rlfj_control.core.params import CONTROLLER_PARAMS, ParameterError, check_value
from rlfj_control.core.transfer import LawChanges, parameter_steps

from .offline import lockstep
from .plant import Plant

_SPECS = {s.name: s for s in CONTROLLER_PARAMS}
TRANSFER_SETTINGS = ('change_fade_s', 'model_change_ramp_s')   # how a change is taken


class SwitchingLaw:
    """The law of ``cp`` until the first sample at or after ``t_change``, then the law of
    ``cp`` updated by ``change`` (None: never), as the controller node changes it
    (:class:`~rlfj_control.core.transfer.LawChanges`): the new law continues the old one's
    run (``carry`` False: it does not), the step at the change fades out over the new
    parameters' ``change_fade_s``, and in 'model' mode a change of the model comes in steps
    over ``model_change_ramp_s``. ``first``: the law of ``cp`` if made already (default: made
    here). ``steps`` > 1: the change is sent as that many equal steps of its numeric
    parameters (:func:`~rlfj_control.core.transfer.parameter_steps`), at ``t_change`` and
    then every ``over_s`` / (steps - 1) s, as a script or a slider would (several due at one
    sample: the newest, as the node takes them). ``step`` as a law's; ``law`` is the law in
    use, ``changes`` the LawChanges."""

    def __init__(self, cp: Mapping, t_change: float, change: Mapping | None = None,
                 carry: bool = True, first=None, steps: int = 1, over_s: float = 0.0):
        self.cp = cp
        self.schedule = ([] if change is None
                         else [(t_change + (over_s * k / (steps - 1) if steps > 1 else 0.0), c)
                               for k, c in enumerate(parameter_steps(cp, change, steps))])
        self.changes = LawChanges(cp, make_law(cp) if first is None else first, carry=carry)
        self.samples = 0

    @property
    def law(self):
        return self.changes.law

    def step(self, t, *states):
        while self.schedule and t >= self.schedule[0][0]:
            self.changes.stage({**self.cp, **self.schedule.pop(0)[1]})
        self.changes.before(t, running=self.samples > 0)
        self.samples += 1
        out = self.changes.after(t, states, self.law.step(t, *states))
        self.changes.prepare()          # as the node, after the sample
        return out


def run_with_change(pp: Mapping, cp: Mapping, t_change: float, change: Mapping | None = None,
                    carry: bool = True, steps: int = 1, over_s: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, object]:
    """(t (N+1,), commands (N+1, 2) of joint 1, e_L (N+1,) of joint 1, the law at the end) of a
    run of ``pp['duration_s']`` under :class:`SwitchingLaw` (``cp``, ``t_change``, ``change``,
    ``carry``, ``steps``, ``over_s``)."""
    plant = Plant.from_params(pp)
    switching = SwitchingLaw(cp, t_change, change, carry, steps=steps, over_s=over_s)
    t, u, e = [], [], []

    def observe(k, plant, out):
        t.append(plant.t)
        u.append((out.u_m[0][0], out.u_m[1][0]))
        e.append(out.e_L[0])

    lockstep(plant, switching, int(round(pp['duration_s'] / plant.dt)), observe)
    return np.array(t), np.array(u), np.array(e), switching.law


def parse_change(items: Sequence[str]) -> dict:
    """``name=value`` items (YAML values) as a controller parameter change, each checked
    against its rule (ParameterError names the parameter and the rule)."""
    change = {}
    for item in items:
        name, sep, text = item.partition('=')
        if not sep or name not in _SPECS:
            raise ParameterError(f'--set {item!r}: expected NAME=VALUE with NAME a controller '
                                 'parameter (README, "Parameters")')
        change[name] = check_value(_SPECS[name], yaml.safe_load(text))
    return change


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='param_change', description=__doc__.splitlines()[0])
    ap.add_argument('--params-file', required=True, help='ROS 2 parameters YAML (config/*.yaml)')
    ap.add_argument('--at', type=float, default=2.0, help='time of the change [s]')
    ap.add_argument('--for', dest='after', type=float, default=1.0,
                    help='simulated time after the change [s]')
    ap.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                    help='a controller parameter to change; none: the law rebuilt with the '
                         'same parameters')
    ap.add_argument('--fresh', action='store_true',
                    help='the new law does not take over the run (a new start-up)')
    ap.add_argument('--steps', type=int, default=1,
                    help='send the change as this many equal steps (numeric parameters)')
    ap.add_argument('--over', type=float, default=0.0,
                    help='... spread over this many seconds from --at [s]')
    args = ap.parse_args(argv)
    try:
        pp = node_params(args.params_file, 'plant')
        cp = node_params(args.params_file, 'controller')
        change = parse_change(args.set)
        parameter_steps(cp, change, args.steps)
        if args.steps > 1 and not args.over > 0.0:
            raise ParameterError(f'--steps {args.steps}: --over must be > 0 s')
    except ParameterError as exc:
        print(f'param_change: {exc}', file=sys.stderr)
        return 2
    over = args.over if args.steps > 1 else 0.0
    pp = dict(pp, duration_s=args.at + over + args.after)
    t, u0, e0, _ = run_with_change(pp, cp, args.at)
    # how the change is taken (its fade, the model ramp) holds for the change itself, not
    # stepped with it
    how_taken = {k: v for k, v in change.items() if k in TRANSFER_SETTINGS}
    stepped = {k: v for k, v in change.items() if k not in TRANSFER_SETTINGS}
    _, u, e, law = run_with_change(pp, {**cp, **how_taken}, args.at, stepped,
                                   carry=not args.fresh, steps=args.steps, over_s=over)
    k = int(np.searchsorted(t, args.at - 1e-9))
    if args.fresh:
        how = 'a new start-up (--fresh)'
    elif isinstance(law, ModelDerivativeLaw) and not law.continues_run:
        how = 'a new start-up (the law, derivative mode or joints changed)'
    else:
        how = 'the run continued'
    when = (f'in {args.steps} equal steps over [{t[k]:g}, {t[k] + over:g}] s' if args.steps > 1
            else f'at t = {t[k]:g} s')
    print(f'{args.params_file}: {change or "same parameters"} {when}, {how}; '
          f'the file\'s plant, dt {pp["dt_s"]:g} s, {args.after:g} s after the change')
    print(f'  u_m1 just before: {u0[k - 1, 0]:.4g} N m; max |u_m1| over the next 20 ms: '
          f'{np.max(np.abs(u[k:k + 20, 0])):.4g} N m')
    print(f'  max |u_m - u_m without the change| after it: {np.max(np.abs(u[k:] - u0[k:])):.4g} '
          f'N m')
    print(f'  max |e_L| after it: {np.max(np.abs(e[k:])):.3g} rad (without the change '
          f'{np.max(np.abs(e0[k:])):.3g} rad); bitwise the same run: '
          f'{np.array_equal(u, u0) and np.array_equal(e, e0)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
