"""The snap-profile start-up plan of ModelDerivativeLaw (``startup_shape: snap``).

The law tracks q_d' = q_d - e_s over the start-up (docs/design.md section 4). Of e_s, the part
that carries the initial error acceleration a0 (the link falling under gravity from zero windup)
is, in normalised time s = tau / T (T = ``startup_s``),

    e_s,a(tau) = a0 T^2 E(s),   E(s) = s^2 / 2 + (four-fold integral of S from 0),

with the snap profile S = E'''' piecewise linear through the values ``snap`` at equally spaced
knots on [0, 1]. So E(0) = E'(0) = E'''(0) = 0, E''(0) = 1 (e_s matches the measured error
acceleration at the start, whatever S), and the plan ends at rest when E, E', E'', E''' and S
vanish at s = 1; the torque, which sees the fourth derivative of the reference, is then
continuous. The values come from an LP over the plants of the uncertainty box
(``python -m rlfj_control.tuning.startup_plan``): the fewest plants whose rotor torque along the
plan exceeds the limit. A cutoff shape (the default 'psi') fixes S up to a0; this leaves it free.

The end conditions are linear in the knot values. Values rounded for a YAML file miss them by
the rounding, so the plan projects the given values onto them (the least change in the
Euclidean norm); a profile that needs more than a rounding's change is refused.
"""
from __future__ import annotations

import functools

import numpy as np

from .law_kernel import plan_segments
from .params import ParameterError

#: The largest projection allowed, relative to max |snap| (rounding to 6 digits moves ~1e-6).
END_TOLERANCE = 1e-3


def knot_values(snap: np.ndarray) -> np.ndarray:
    """(P, V, A, J) of E at every knot (rows), integrating the piecewise-linear snap exactly."""
    n = snap.size
    x = 1.0 / (n - 1)
    out = np.zeros((n, 4))
    out[0] = (0.0, 0.0, 1.0, 0.0)
    for k in range(n - 1):
        P, V, A, J = out[k]
        a, b = snap[k], (snap[k + 1] - snap[k]) / x
        out[k + 1] = (P + V * x + A * x * x / 2 + J * x ** 3 / 6 + a * x ** 4 / 24
                      + b * x ** 5 / 120,
                      V + A * x + J * x * x / 2 + a * x ** 3 / 6 + b * x ** 4 / 24,
                      A + J * x + a * x * x / 2 + b * x ** 3 / 6,
                      J + a * x + b * x * x / 2)
    return out


@functools.lru_cache(maxsize=8)
def end_conditions(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(M, b) with M snap = b exactly when the plan of ``n`` knot values ends at rest: E and
    its first three derivatives, and the snap, zero at s = 1 (the end values are affine in
    the snap values). Read-only and kept per n: n + 1 integrations of the plan in Python cost
    7 ms at 40 knots, most of a law build with startup_shape 'snap' (robust.yaml), and a
    run-time parameter change builds the law again (core/transfer.py)."""
    base = knot_values(np.zeros(n))[-1]
    M = np.stack([knot_values(e)[-1] - base for e in np.eye(n)], axis=1)
    out = np.vstack([M, np.eye(n)[-1]]), -np.concatenate([base, [0.0]])
    for a in out:
        a.flags.writeable = False
    return out


class SnapPlan:
    """E(s), E'(s), E''(s) of the module docstring for a snap profile at equally spaced knots.

    ``snap`` (N >= 3 values, knots s_k = k / (N - 1)) is projected onto the end conditions
    E(1) = E'(1) = E''(1) = E'''(1) = S(1) = 0; :class:`ParameterError` if that moves it by more
    than END_TOLERANCE of its largest value (it then does not describe a plan that ends at rest).
    """

    def __init__(self, snap) -> None:
        c = np.asarray(snap, float)
        if c.ndim != 1 or c.size < 3 or not np.all(np.isfinite(c)):
            raise ParameterError("parameter 'startup_snap' breaks the rule: at least 3 finite "
                                 f'values, got {list(np.atleast_1d(c))}')
        M, b = end_conditions(c.size)
        end = M @ c - b                                   # the end values at s = 1
        fix = np.linalg.lstsq(M, -end, rcond=None)[0]
        scale = max(float(np.max(np.abs(c))), 1.0)
        if float(np.max(np.abs(fix))) > END_TOLERANCE * scale:
            raise ParameterError(
                "parameter 'startup_snap' breaks the rule: the plan must end at rest (E, E', "
                "E'', E''' and the snap zero at s = 1, to a rounding); it misses by "
                + ', '.join(f'{v:.3g}' for v in end))
        self.snap = c + fix
        self.knots = knot_values(self.snap)                               # (N, 4)

    def __call__(self, s):
        """(E, E', E'') at normalised times s (array or float): the polynomial of the first
        interval continues for s < 0 (as the cutoff psi does, for the derivative stencils
        before the start), and all three are 0 for s >= 1."""
        E, E1, E2, _, _ = derivatives(self.snap, self.knots, s)
        done = np.asarray(s) >= 1.0
        return (np.where(done, 0.0, E), np.where(done, 0.0, E1), np.where(done, 0.0, E2))


def snap_plan(snap) -> SnapPlan:
    """``SnapPlan(snap)``, kept per tuple of values: the rules of startup_snap and
    length_plan_snaps (core/params.py) and the law's build each make the plan of a parameter
    set, once at the start and again at every run-time parameter change (core/transfer.py),
    and the plan's integration in Python is most of the rules' time. The plan is shared: its
    arrays are not to be written. They stay writeable because the law's kernels take them, and
    numba types a read-only array as another type, one law_kernel.warm_up does not compile
    (the first sample would wait some 15 s for the compiler). :class:`ParameterError` as
    SnapPlan (an error is not kept)."""
    return _snap_plan(tuple(float(v) for v in np.ravel(snap)))


@functools.lru_cache(maxsize=32)
def _snap_plan(snap: tuple) -> SnapPlan:
    return SnapPlan(snap)


def derivatives(snap: np.ndarray, knots: np.ndarray, s):
    """E and its first four derivatives at s (a float or an array), for the knot values
    ``knots`` of :func:`knot_values` (no end conditions imposed: also for the basis of the
    design LP). Evaluated by the law's compiled kernel, the one implementation of the plan."""
    s = np.asarray(s, float)
    out = plan_segments(np.ascontiguousarray(snap, float), np.ascontiguousarray(knots, float),
                        np.ascontiguousarray(s.reshape(-1)))
    return tuple(v.reshape(s.shape) for v in out)
