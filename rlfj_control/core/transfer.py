"""Bumpless transfer of a run-time parameter change: the step that the new parameters make in
the commands at the sample of the change, faded out.

At the change, the new law continues the old one's run (its start-up reference and integral,
:meth:`~rlfj_control.core.law.ModelDerivativeLaw.continue_from`), but its gains act at once on
the present errors. In a stiff cascade that alone is a step: tuned.yaml's u_m moves by about
k_pi gamma_2 x k_eta gamma_2 = 9.1e3 N m per rad of change in the windup target, so alpha
25 -> 22 at steady tracking steps u_m by 22 N m (``python -m rlfj_sim.param_change``). The
classical remedy (bumpless transfer, as for a PID's gain change in a drive): at the sample t_c
of the change, both laws answer the same state; their difference d = u_m,old - u_m,new is
added to the new law's commands with the weight w(s) = (1 - s)^3 (1 + 3 s + 6 s^2), s = (t -
t_c) / T, which falls from 1 to 0 over T with zero slope and curvature at both ends. So the
command is continuous at t_c, its first two derivatives add at most 1.9 |d| / T and 5.8 |d| /
T^2, and from t_c + T on it is the new law's alone. The loop sees d w as a disturbance torque
that decays smoothly; the limit clip applies after the sum.

Changes that come faster than T (a script or a slider sending a parameter every few samples)
superpose: each change's own step d_k = u_m,k-1 - u_m,k fades on its own clock, w((t - t_k) / T)
d_k, and the fades still running add (the command is continuous at every change, and each
step has faded T after its change). Restarting the running fades at each change instead (the
old fade's remainder taken into the new step at full weight) keeps the past steps from ever
fading while changes keep coming: tuned.yaml with K1 ramped 10 -> 10.2 N m/rad in 1000
changes over 1 s lost tracking (|e_L| 1.94 rad), and 100 link-mass changes 1 -> 1.02 kg over
1 s drove u_m to the 50 N m limit (``python -m rlfj_sim.param_change --steps``).

A change of the model in derivative mode 'model' is more than a step to fade: that mode
trusts its model for the derivative terms, so the new law's windup target differs, and the
stiff cascade moves there within some 50 ms whatever the fade (one change of tuned.yaml's link
mass by 2 %: u_m 48.8 N m away from the run without it; a gear ratio by 2 %: tracking lost,
|e_L| 2.58 rad). Sent in small steps, it is not (100 steps over 1 s: 0.65 N m; the gear ratio:
7.5 N m, |e_L| 4.8e-4 rad). So :class:`ModelRamp` sends such a change in equal steps every
``MODEL_RAMP_STEP_S`` over ``model_change_ramp_s``, and :class:`LawChanges` applies the
changes, ramps and fades of a running law, for the controller node and the offline tools alike.
'corrected' mode measures its model's error (the residual of the measured acceleration) and
takes a change at once.

A law build (0.4 ms in 'model' mode, 2.4 ms in 'corrected' with robust.yaml's 'snap' start-up)
does not fit beside the law's step in a 1 ms sample, and a ramp builds one every 10 ms. So the
law of a change is built between samples: at the parameter call that stages it, and for a
ramp's next step after a sample's command is out (:meth:`LawChanges.prepare`). The sample of
the change then only continues the run (:func:`~.law.continue_run`), steps the old law once
more for the step to fade, and fades. Built at the sample instead, tuned.yaml's ramp-step
samples took p50 879 us, max 2053 us to their command; built between samples, p50 224 us, max
406 us (``python benchmarks/param_change_cost.py``).
"""
from __future__ import annotations

import math
from typing import Callable, Mapping

import numpy as np

from .law import LawOutput, build_law, continue_run
from .params import CONTROLLER_PARAMS, MODEL_PARAMS, ParameterError, check_value

_SPECS = {s.name: s for s in CONTROLLER_PARAMS}
#: the parameters of the model (2.1)-(2.3) that a ramp moves: MODEL_PARAMS' numeric ones
MODEL_NUMBERS = tuple(s.name for s in MODEL_PARAMS if s.kind in ('double', 'double_array'))
MODEL_RAMP_STEP_S = 0.01    # the interval of a model ramp's steps [s]


def fade_weight(s: float) -> float:
    """w(s) = (1 - s)^3 (1 + 3 s + 6 s^2) on [0, 1]: 1 at s <= 0, 0 at s >= 1, C^2 at both."""
    if s <= 0.0:
        return 1.0
    if s >= 1.0:
        return 0.0
    r = 1.0 - s
    return r * r * r * (1.0 + 3.0 * s + 6.0 * s * s)


class CommandFade:
    """The fade of one change: ``apply`` after every step of the new law until ``done``.

    ``old``: the law before the change (stepped once more, at the first sample of the new
    one, for its command on that state); ``fade_s``: T [s] (> 0); ``limit``: the new law's
    command limit (2,) [N m] or None, applied after the sum where > 0; ``old_fade``: the fade
    still running when the change came, which goes on fading on its own clock, its step added
    to this one's (module docstring).
    """

    def __init__(self, old, fade_s: float, limit=None, old_fade: 'CommandFade | None' = None):
        if not fade_s > 0.0:
            raise ValueError(f'fade time must be > 0 s, got {fade_s!r}')
        self.old = old
        self.old_fade = None if old_fade is None or old_fade.done else old_fade
        self.fade_s = float(fade_s)
        self.limit = limit
        self.steps = None       # [(t_k [s], T_k [s], d_k per actuator)]: the running steps
        self.done = False

    def _begin(self, t: float, states: tuple, out: LawOutput) -> None:
        """At the first sample after the change: the step d between the old law's command
        and the new one's ``out`` on this state, after the steps of the older fades still
        running (one with no sample yet begins too, against the old law's command)."""
        if self.steps is not None:
            return
        old = self.old.step(t, *states)
        older = []
        if self.old_fade is not None:
            self.old_fade._begin(t, states, old)
            older = self.old_fade.steps
        offset = tuple(np.asarray(uo, float) - np.asarray(un, float)
                       for uo, un in zip(old.u_m, out.u_m))
        self.steps = older + [(t, self.fade_s, offset)]
        self.old = self.old_fade = None           # not needed any more

    def apply(self, t: float, states: tuple, out: LawOutput) -> LawOutput:
        """The new law's output ``out`` at time t [s] for the sample ``states`` (q, dq, q_m1,
        dq_m1, q_m2, dq_m2), with the faded steps added to u_m."""
        self._begin(t, states, out)
        weighted = [(fade_weight((t - t_k) / T_k), d) for t_k, T_k, d in self.steps]
        self.steps = [step for step, (w, _) in zip(self.steps, weighted) if w > 0.0]
        if not self.steps:
            self.done = True
            return out
        u_m = []
        for i, u in enumerate(out.u_m):
            for w, d in weighted:
                if w > 0.0:
                    u = u + w * d[i]
            lim = 0.0 if self.limit is None else self.limit[i]
            if lim > 0.0:
                u = np.minimum(np.maximum(u, -lim), lim)
            u_m.append(u)
        out.u_m = tuple(u_m)
        return out


def parameter_steps(start: Mapping, change: Mapping, steps: int) -> list[dict]:
    """The values of ``change`` reached from those of ``start`` in ``steps`` equal steps (the
    last is ``change`` itself), one dict per step; steps > 1 only for numeric parameters
    (double, arrays of them), each value checked against its rule (ParameterError)."""
    if steps < 1:
        raise ParameterError(f'steps: at least 1, got {steps}')
    if steps == 1:
        return [dict(change)]
    out = [{} for _ in range(steps)]
    for name, value in change.items():
        kind = _SPECS[name].kind
        if kind not in ('double', 'double_array'):
            raise ParameterError(f"{steps} steps: '{name}' is a {kind}; only numeric "
                                 'parameters (double, double_array) can be stepped')
        a, b = np.asarray(start[name], float), np.asarray(value, float)
        if a.shape != b.shape:
            raise ParameterError(f"{steps} steps: '{name}' changes its length ({a.size} -> "
                                 f'{b.size}); it cannot be stepped')
        for k in range(1, steps + 1):
            v = b if k == steps else a + (b - a) * (k / steps)
            out[k - 1][name] = check_value(_SPECS[name], v.tolist() if v.ndim else float(v))
    return out


class ModelRamp:
    """A run-time change from the parameter set ``old`` to ``new`` (both validated) whose
    model parameters go into the law in equal steps, one every MODEL_RAMP_STEP_S over
    ``new['model_change_ramp_s']`` (module docstring); the other parameters of the change
    come with the first step. :meth:`due` gives the set to take into use at a sample.
    :meth:`between` makes one only where a ramp applies."""

    def __init__(self, old: Mapping, new: Mapping, names: list[str]):
        n = max(1, math.ceil(new['model_change_ramp_s'] / MODEL_RAMP_STEP_S - 1e-9))
        self.sets = [{**new, **step}
                     for step in parameter_steps(old, {k: new[k] for k in names}, n)]
        self.t0 = None
        self.next = 0               # the index of the next set to hand out

    @classmethod
    def between(cls, old: Mapping, new: Mapping) -> 'ModelRamp | None':
        """The ramp of the change ``old`` -> ``new``, or None where there is none to make: a
        robust law in 'model' mode before and after, the same joints and model, a change of
        some model parameter, and model_change_ramp_s > 0."""
        same = all(old[k] == new[k] for k in ('law', 'derivative_mode', 'joints', 'model'))
        if not (same and new['law'] == 'robust' and new['derivative_mode'] == 'model'
                and new['model_change_ramp_s'] > 0.0):
            return None
        names = [k for k in MODEL_NUMBERS if old[k] != new[k]]
        return cls(old, new, names) if names else None

    @property
    def done(self) -> bool:
        return self.next >= len(self.sets)

    def due(self, t: float) -> dict | None:
        """The parameter set to take into use at the sample t [s] (the newest step due; the
        first at the first sample asked), or None."""
        if self.t0 is None:
            self.t0 = t
        k = min(int(math.floor((t - self.t0) / MODEL_RAMP_STEP_S + 1e-9)), len(self.sets) - 1)
        if k < self.next:
            return None
        self.next = k + 1
        return self.sets[k]


class LawChanges:
    """The run-time parameter changes of a running law, as the controller node applies them:
    :meth:`stage` a validated parameter set between two samples; :meth:`before` the next step
    takes it into use (or a ramp's next step, :class:`ModelRamp`): its law continues the run of
    the last (:func:`~.law.continue_run`), and the fade of its step starts
    (:class:`CommandFade`, superposed on any still running); :meth:`after` the step adds the
    faded steps. ``params``, ``law``: the set and the law in use.

    The law of a set is built between samples where it can be: :meth:`prepare` (after a
    sample's command is out, and at :meth:`stage`) builds the law of the set the next
    :meth:`before` will take, so the sample of a change only continues the run, steps the old
    law once more (for the step to fade) and fades; where it has not (a ramp's step skipped
    by sparse samples), :meth:`before` builds it. A build costs 0.4 ms in 'model' mode
    (tuned.yaml) and 2.4 ms in 'corrected' mode (robust.yaml), against a 1 ms period
    (``benchmarks/param_change_cost.py``). ``build(p, replaces)`` makes the law of ``p`` for a
    change of the law ``replaces`` (default :func:`~.law.build_law`); ``carry`` False: a new
    law does not continue the run (a comparison)."""

    def __init__(self, params: Mapping, law, build: Callable | None = None,
                 carry: bool = True):
        self.params, self.law = params, law
        self.build = build or (lambda p, replaces: build_law(p, replaces=replaces))
        self.carry = carry
        self.staged = None          # the set to take into use at the next before()
        self._staged_ramp = None    # its ramp from params, should the loop run (ModelRamp)
        self.ramp = None            # the ramp in use
        self.fade = None
        self._ready = None          # (parameter set, its law built by prepare)

    def stage(self, params: Mapping) -> None:
        """A validated run-time change, taken into use at the next :meth:`before`; its law
        (or its ramp's first step's) is built now (:meth:`prepare`)."""
        self.staged = params
        self._staged_ramp = ModelRamp.between(self.params, params)
        self.prepare()

    def _next_set(self) -> Mapping | None:
        """The parameter set the next :meth:`before` of a running loop takes into use, or
        None: the staged one (its ramp's first step), else a running ramp's next step."""
        if self.staged is not None:
            ramp = self._staged_ramp
            return self.staged if ramp is None else ramp.sets[0]
        if self.ramp is not None and not self.ramp.done:
            return self.ramp.sets[self.ramp.next]
        return None

    def prepare(self) -> bool:
        """Between samples: build the law of the set the next :meth:`before` takes into use
        (not yet continuing the run: that is done at the change). Returns whether it built."""
        p = self._next_set()
        if p is None or (self._ready is not None and self._ready[0] is p):
            return False
        self._ready = (p, self.build(p, self.law if self.carry else None))
        return True

    def restart(self) -> None:
        """A new run (a new time base): the law of the newest parameters (a running ramp's
        last step) built afresh, nothing faded; a staged change stays staged (its ramp from
        the newest parameters)."""
        if self.ramp is not None:
            self.params, self.ramp = self.ramp.sets[-1], None
        self.fade = self._ready = None
        self.law = self.build(self.params, None)
        if self.staged is not None:
            self.stage(self.staged)

    def before(self, t: float, running: bool = True) -> str | None:
        """At the sample t [s], before the law's step: 'change' if a staged change came into
        use, 'ramp' for a ramp's further step, else None. ``running`` False (no sample
        answered yet): a change comes at once, with nothing to fade."""
        p, what = None, None
        if self.staged is not None:
            new, self.ramp = self.staged, (self._staged_ramp if running else None)
            self.staged = self._staged_ramp = None
            p, what = (new if self.ramp is None else self.ramp.due(t)), 'change'
        elif self.ramp is not None:
            p, what = self.ramp.due(t), 'ramp'
        if self.ramp is not None and self.ramp.done:
            self.ramp = None
        if p is None:
            return None
        old, ready, self._ready = self.law, self._ready, None
        replaces = old if self.carry else None
        law = ready[1] if ready is not None and ready[0] is p else self.build(p, replaces)
        if replaces is not None:
            continue_run(law, replaces)
        self.law, self.params = law, p
        if running and p['change_fade_s'] > 0.0:
            self.fade = CommandFade(old, p['change_fade_s'], self.law.command_limit, self.fade)
        return what

    def after(self, t: float, states: tuple, out: LawOutput) -> LawOutput:
        """The law's output ``out`` at the sample t for ``states``, with the faded steps of
        the changes added (and the law told what was sent)."""
        if self.fade is None:
            return out
        out = self.fade.apply(t, states, out)
        self.law.sent(out.u_m)
        if self.fade.done:
            self.fade = None
        return out
