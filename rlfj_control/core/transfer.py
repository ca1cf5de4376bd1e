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
1 s drove u_m to the 50 N m limit (test_law_continuation.py).
"""
from __future__ import annotations

import numpy as np

from .law import LawOutput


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
