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
    still running when the change came (a change during a fade starts from the command the
    old law and its fade gave).
    """

    def __init__(self, old, fade_s: float, limit=None, old_fade: 'CommandFade | None' = None):
        if not fade_s > 0.0:
            raise ValueError(f'fade time must be > 0 s, got {fade_s!r}')
        self.old = old
        self.old_fade = None if old_fade is None or old_fade.done else old_fade
        self.fade_s = float(fade_s)
        self.limit = limit
        self.t_c = None
        self.offset = None          # d = u_m,old - u_m,new at t_c, per actuator
        self.done = False

    def apply(self, t: float, states: tuple, out: LawOutput) -> LawOutput:
        """The new law's output ``out`` at time t [s] for the sample ``states`` (q, dq, q_m1,
        dq_m1, q_m2, dq_m2), with the faded step added to u_m."""
        if self.offset is None:
            old = self.old.step(t, *states)
            if self.old_fade is not None:
                old = self.old_fade.apply(t, states, old)
            self.t_c = t
            self.offset = tuple(np.asarray(uo, float) - np.asarray(un, float)
                                for uo, un in zip(old.u_m, out.u_m))
            self.old = self.old_fade = None          # not needed any more
        w = fade_weight((t - self.t_c) / self.fade_s)
        if w == 0.0:
            self.done = True
            return out
        u_m = []
        for i, (u, d) in enumerate(zip(out.u_m, self.offset)):
            u = u + w * d
            lim = 0.0 if self.limit is None else self.limit[i]
            if lim > 0.0:
                u = np.minimum(np.maximum(u, -lim), lim)
            u_m.append(u)
        out.u_m = tuple(u_m)
        return out
