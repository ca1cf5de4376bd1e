"""How much torque does the start-up need at least? A linear-program bound, for any controller.

The paper's initial state has zero windup under full gravity (q = pi/2, G = m g L), while issue
3 asks the link to be within ``tol`` of q_d (5.2) from t = 1 s on with actuators limited to
+/-50 N m. Whether a plant of the +/-50 % box can do that at all is a property of the plant,
not of a control law: this module computes, for a single-link plant, a lower bound P* on the
peak actuator torque max_t |u_mi(t)| of ANY input that starts from the plant's initial state
and keeps |e_L(t)| <= tol on [t_on, t_end]. P* > limit means no controller can meet the
figure on that plant; P* well below the limit means the plant allows it and a failure is the
controller's.

The bound is a linear program (scipy's HiGHS): the model (2.1)-(2.3) with the gravity torque
G(q) = m g L sin q replaced by a free input g(t) held over each interval, constrained by what
sin can be on the allowed range q in [q_lo, q_hi] (within [0, pi], where sin is concave):
above the chord of sin over the range and below its tangents at 9 points, both at the
interval's mid position. Every trajectory of the true plant that stays in the range is a
feasible point (to the discretisation: inputs and g held over ``dt``; halving dt from 10 ms
changes P* by 3e-4 N m on the nominal plant), so the LP's minimum is a lower bound on its peak. The
linear part (springs, rotor inertia and damping, gear ratios, disturbances (5.3)) is the
plant's own (:class:`~rlfj_sim.plant.Plant`'s model with gravity off), discretised exactly.

:func:`achievable_start` brackets P* from above: an input that does it, found by sequential
linear programming with gravity linearised, then checked by driving the plant itself open loop.

``python -m rlfj_sim.startup_bound [--config config/robust.yaml] [--windup-gap RAD]`` prints
both for the nominal plant, the 20 seeded plants and the 256 corners of check_issue3's
robustness section; ``--windup-gap 0`` asks the same of inputs that keep both windups equal,
as the paper's cascade does (eta_i = 1/2 u_L - z_i -> 0, (3.7)). For a plant the two leave
undecided (bound <= limit < input found) it adds :func:`tightened_peak_bound`, which assumes
no position range: above the limit, no input within the limit does it.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from functools import partial
from typing import Mapping

import numpy as np

from rlfj_control.core.law import trajectory_from_params
from rlfj_control.core.model import model_from_params

N_TANGENTS = 9


@dataclass(frozen=True)
class Start:
    """Where a program starts: time ``t0`` [s], state ``x0`` (q, dq, q_m1, dq_m1, q_m2, dq_m2)
    of one joint, and the actuators (1, 2) that give no torque from t0 on (``failed``)."""

    t0: float
    x0: tuple
    failed: tuple = field(default=())


def initial_start(pp: Mapping) -> Start:
    """The plant's initial state at t = 0: q0, dq0 and both rotors at zero windup."""
    q0, dq0 = pp['q0_rad'][0], pp['dq0_rad_s'][0]
    gam = (pp['gear_ratio_1'][0], pp['gear_ratio_2'][0])
    return Start(0.0, (q0, dq0, q0 / gam[0], dq0 / gam[0], q0 / gam[1], dq0 / gam[1]))


def require_sin_link(pp: Mapping, prog: str) -> None:
    """ValueError naming ``prog`` unless ``pp`` is a single link with the 'sin' gravity
    convention, the only plant the programs cover (m g L sin q relaxed on [0, pi])."""
    if len(pp['joints']) != 1 or pp.get('model', 'single_link') != 'single_link' \
            or pp['gravity_convention'] != 'sin':
        raise ValueError(f"{prog}: a single-link plant with gravity_convention 'sin'")


def _linear_part(pp: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of dx/dt = A x + B w for one joint with gravity off, w = (u1, u2, T_L, T_m1,
    T_m2): columns of the model's own derivative (exactly linear without gravity)."""
    model = model_from_params(dict(pp, gravity_mps2=0.0))
    n = 6

    def f(x, w):
        one = lambda v: np.array([v])  # noqa: E731
        return model.derivative(x, one(w[0]), one(w[1]), one(w[2]), one(w[3]), one(w[4]))
    zero_x, zero_w = np.zeros(n), np.zeros(5)
    A = np.stack([f(np.eye(n)[j], zero_w) for j in range(n)], axis=1)
    B = np.stack([f(zero_x, np.eye(5)[j]) for j in range(5)], axis=1)
    return A, B


def peak_torque_bound(pp: Mapping, cp: Mapping, tol: float = 2e-2, t_on: float = 1.0,
                      t_end: float = 1.3, dt: float = 0.01,
                      q_range: tuple[float, float] | None = None,
                      windup_gap: float | None = None, start: Start | None = None) -> float:
    """Lower bound P* [N m] on max_t |u_mi(t)| of any input on [0, t_end] that keeps
    |q(t) - q_d(t)| <= tol [rad] on [t_on, t_end] (q_d of the controller parameters ``cp``)
    from the plant's initial state (q0, dq0 and rotors at zero windup), for a single-link plant
    (gravity convention 'sin'); inf if no input does. q_range (default [pi/2 - 0.6, pi/2 +
    1.2] rad): the positions the link may take, inside [0, pi]. windup_gap [rad]: also keep
    |z_1 - z_2| <= windup_gap at every step, the windups the paper's cascade makes equal, each
    1/2 u_L (3.7) (None: free). start: another start than the initial state (a
    :class:`Start`; the program then runs from its t0 to t_end)."""
    res, _ = _program(pp, cp, tol, t_on, t_end, dt, q_range, windup_gap=windup_gap, start=start)
    return float('inf') if res is None else float(res.fun)


def achievable_start(pp: Mapping, cp: Mapping, tol: float = 2e-2, t_on: float = 1.0,
                     t_end: float = 1.3, dt: float = 0.01, iterations: int = 12,
                     windup_gap: float | None = None, q_range: tuple[float, float] | None = None,
                     start: Start | None = None) -> tuple[float, float, np.ndarray]:
    """An input that does it: (peak [N m], max |e_L| on [t_on, t_end] [rad], u (N, 2)) of
    the piecewise-constant rotor torques u (held over ``dt``) found by sequential linear
    programming (gravity linearised about the previous iterate, 9 tenths of ``tol`` asked)
    and then checked on the plant itself: :class:`~rlfj_sim.plant.Plant` (RK4 at its dt, the
    true m g L sin q, the disturbances) driven open loop by u. The peak is an upper bound on
    what the best controller needs, if the max |e_L| returned is <= tol. An SLP step whose
    program fails (infeasible within its trust region, or the solver's numerical trouble) ends
    the search at the previous iterate, which the plant then checks as any other; RuntimeError
    if the first fails. windup_gap, q_range, start: as in :func:`peak_torque_bound`."""
    res, idx = _program(pp, cp, 0.9 * tol, t_on, t_end, dt, q_range,  # start: the relaxation
                        windup_gap=windup_gap, start=start)
    if res is None:
        raise RuntimeError('startup_bound: no input keeps the link on q_d (relaxation '
                           'infeasible)')
    q = res.x[0:idx[0]:6]
    around = 0.5 * (q[:-1] + q[1:])
    u = None
    for _ in range(iterations):
        try:
            res, idx = _program(pp, cp, 0.9 * tol, t_on, t_end, dt, q_range, around=around,
                                windup_gap=windup_gap, start=start)
        except RuntimeError:
            if u is None:
                raise
            break
        if res is None:
            if u is None:
                raise RuntimeError('startup_bound: no input found (the linearised program is '
                                   'infeasible)')
            break
        x = res.x
        q = x[0:idx[0]:6]
        new = 0.5 * (q[:-1] + q[1:])
        u = np.stack([x[idx[1]:idx[2]], x[idx[2]:idx[3]]], axis=1)
        if np.max(np.abs(new - around)) < 1e-6:
            break
        around = new
    peak, err = _open_loop(pp, cp, u, dt, t_on, t_end, start or initial_start(pp))
    return peak, err, u


def _open_loop(pp, cp, u, dt, t_on, t_end, start: Start) -> tuple[float, float]:
    """(max |u|, max |e_L| on [t_on, t_end]) of the plant driven by u held over dt from
    ``start`` (its failed actuators give no torque)."""
    from rlfj_sim.plant import Plant
    plant = Plant.from_params(dict(pp, torque_limit_Nm=[1e9, 1e9]))
    plant.start_at(start.t0, start.x0, start.failed)
    q_ref = trajectory_from_params(cp)
    hold = int(round(dt / plant.dt))
    err = 0.0
    for k in range(int(round((t_end - start.t0) / plant.dt)) + 1):
        if plant.t >= t_on - 1e-9:
            err = max(err, float(np.max(np.abs(q_ref(plant.t)[0] - plant.blocks()[0]))))
        if k < len(u) * hold:
            uk = u[k // hold]
            plant.step(np.array([uk[0]]), np.array([uk[1]]))
    return float(np.max(np.abs(u))), err


def _program(pp, cp, tol, t_on, t_end, dt, q_range, around=None, windup_gap=None, start=None):
    """The linear program: minimise P over x_0..x_N, u1, u2, g (N each), P. Gravity g over
    each interval: between the chord and tangents of sin on q_range (a relaxation), or, with
    ``around`` (N,), m g L sin linearised about those mid positions (one SLP step, within a
    trust region of 0.1 rad). ``windup_gap``: |z_1 - z_2| <= it at every step. Returns (scipy
    result or None if infeasible, (nx, iu1, iu2, ig, iP))."""
    lo, hi = q_range or (np.pi / 2 - 0.6, np.pi / 2 + 1.2)
    if not 0.0 <= lo < hi <= np.pi:
        raise ValueError(f'startup_bound: q_range [{lo}, {hi}] must lie inside [0, pi]')
    gravity = ('around', around) if around is not None else ('range', lo, hi)
    lp = _assemble(pp, cp, tol, t_on, t_end, dt, gravity, windup_gap, start)
    lp.rows += [r for k in range(lp.N + 1) for r in ({6 * k: 1.0}, {6 * k: -1.0})]
    lp.rhs += [v for _ in range(lp.N + 1) for v in (hi, -lo)]
    return lp.solve(lp.peak_objective()), lp.idx


class _LP:
    """The start-up program's constraints (rows as {column: coefficient} dicts) and columns:
    x_0..x_N (6 each), u1, u2, g (N each), P; :meth:`solve` minimises a given objective."""

    def __init__(self, N, nv, idx, eq_rows, beq, rows, rhs, bounds):
        self.N, self.nv, self.idx = N, nv, idx
        self.eq_rows, self.beq, self.rows, self.rhs, self.bounds = eq_rows, beq, rows, rhs, bounds
        self._mats = None

    def peak_objective(self) -> np.ndarray:
        c = np.zeros(self.nv)
        c[self.idx[4]] = 1.0
        return c

    def solve(self, c):
        """scipy's result, or None if the program is infeasible (RuntimeError on any other
        failure); HiGHS' interior-point method again where its default reports numerical
        trouble. The matrices are built once, on the first call."""
        from scipy.optimize import linprog
        if self._mats is None:
            self._mats = (_matrix(self.rows, self.nv), np.array(self.rhs),
                          _matrix(self.eq_rows, self.nv), np.array(self.beq))
        A_ub, b_ub, A_eq, b_eq = self._mats
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=self.bounds,
                      method='highs')
        if res.status == 4:     # numerical trouble in HiGHS' simplex (seen on corner++-++---
            res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,  # after a failure):
                          bounds=self.bounds, method='highs-ipm')         # its interior point
        if res.status == 2:
            return None
        if res.status != 0:
            raise RuntimeError(f'startup_bound: the linear program failed: {res.message}')
        return res


def _assemble(pp, cp, tol, t_on, t_end, dt, gravity, windup_gap=None, start=None) -> _LP:
    """The start-up program for a single-link plant: the exact discretisation of its linear
    part (inputs u1, u2 and gravity g held over each interval of dt), the state of ``start``
    (default :func:`initial_start`) at its t0, u_i = 0 for its failed actuators, |u_i|
    <= P, |e_L| <= tol at the samples from t_on, |z_1 - z_2| <= windup_gap (None: free), and
    gravity by ``gravity``: ('range', lo, hi) with (N,) arrays or scalars: g_k between the chord
    and 9 tangents of m g L sin over [lo_k, hi_k] (inside [0, pi]: sin concave) at the
    interval's mid position; ('around', a): m g L sin linearised about the mid positions a
    (N,), |q_mid - a| <= 0.1 rad; ('any',): |g| <= m g L, which holds for any q."""
    from scipy.linalg import expm
    require_sin_link(pp, 'startup_bound')
    start = start or initial_start(pp)
    N = int(round((t_end - start.t0) / dt))
    m, L, g0 = pp['link_mass_kg'][0], pp['link_length_m'][0], pp['gravity_mps2']
    mgl, M = m * g0 * L, m * L * L
    A, B = _linear_part(pp)
    Bg = np.zeros((6, 1))
    Bg[1, 0] = -1.0 / M                                  # gravity acts on the link (2.1)
    Bw = np.hstack([B[:, :2], Bg, B[:, 2:]])             # w = u1, u2, g, T_L, T_m1, T_m2
    E = expm(np.block([[A, Bw], [np.zeros((6, 12))]]) * dt)
    Ad, Bd = E[:6, :6], E[:6, 6:]
    q_ref = trajectory_from_params(cp)
    t = start.t0 + np.arange(N + 1) * dt
    tm = t[:-1] + dt / 2
    dist = np.stack([pp['T_L_amplitude_Nm'] * np.sin(pp['T_L_frequency_rad_s'] * tm),
                     pp['T_m_amplitude_Nm'] * np.sin(pp['T_m_frequency_rad_s'] * tm),
                     pp['T_m_amplitude_Nm'] * np.sin(pp['T_m_frequency_rad_s'] * tm)], 1)
    nx = 6 * (N + 1)
    iu1, iu2, ig, iP = nx, nx + N, nx + 2 * N, nx + 3 * N
    nv = iP + 1
    gam = (pp['gear_ratio_1'][0], pp['gear_ratio_2'][0])
    x0 = np.asarray(start.x0, dtype=float)
    eq_rows, beq = [], []
    for i in range(6):
        eq_rows.append({i: 1.0})
        beq.append(x0[i])
    for k in range(N):           # x_{k+1} = Ad x_k + Bd (u1, u2, g, T_L, T_m1, T_m2)_k
        for i in range(6):
            row = {6 * (k + 1) + i: 1.0, iu1 + k: -Bd[i, 0], iu2 + k: -Bd[i, 1],
                   ig + k: -Bd[i, 2]}
            for j in range(6):
                row[6 * k + j] = row.get(6 * k + j, 0.0) - Ad[i, j]
            eq_rows.append(row)
            beq.append(Bd[i, 3:] @ dist[k])
    rows, rhs = [], []
    bounds = [(None, None)] * nv
    for a in start.failed:                               # a failed actuator gives no torque
        bounds[(iu1, iu2)[a - 1]:(iu1, iu2)[a - 1] + N] = [(0.0, 0.0)] * N
    if gravity[0] == 'range':
        ranges = [np.broadcast_to(np.asarray(b, float), (N,)) for b in gravity[1:]]
    for k in range(N):
        mid = {6 * k: 0.5, 6 * (k + 1): 0.5}             # q at the interval's middle
        for iu in (iu1, iu2):                            # |u_i| <= P
            rows += [{iu + k: 1.0, iP: -1.0}, {iu + k: -1.0, iP: -1.0}]
            rhs += [0.0, 0.0]
        if gravity[0] == 'any':
            bounds[ig + k] = (-mgl, mgl)
        elif gravity[0] == 'around':  # g = m g L (sin a + cos a (q - a)), |q - a| <= 0.1 rad
            a = gravity[1][k]
            eq_rows.append({ig + k: 1.0, **{j: -mgl * np.cos(a) * c for j, c in mid.items()}})
            beq.append(mgl * (np.sin(a) - np.cos(a) * a))
            rows += [dict(mid), {j: -c for j, c in mid.items()}]
            rhs += [a + 0.1, -(a - 0.1)]
        else:
            lo, hi = ranges[0][k], ranges[1][k]
            if hi > lo:   # g >= m g L (sin lo + chord (q - lo)): sin lies above its chord
                chord = (np.sin(hi) - np.sin(lo)) / (hi - lo)
                rows.append({ig + k: -1.0, **{j: mgl * chord * c for j, c in mid.items()}})
                rhs.append(-mgl * (np.sin(lo) - chord * lo))
            for a in np.linspace(lo, hi, N_TANGENTS):    # g <= m g L (sin a + cos a (q - a))
                rows.append({ig + k: 1.0, **{j: -mgl * np.cos(a) * c for j, c in mid.items()}})
                rhs.append(mgl * (np.sin(a) - np.cos(a) * a))
    for k in range(N + 1):
        if windup_gap is not None:      # z_1 - z_2 = q_m1 - q_m2 - (1/gamma_1 - 1/gamma_2) q
            gap = {6 * k + 2: 1.0, 6 * k + 4: -1.0, 6 * k: 1.0 / gam[1] - 1.0 / gam[0]}
            rows += [gap, {j: -c for j, c in gap.items()}]
            rhs += [windup_gap, windup_gap]
        if t[k] >= t_on - 1e-9:
            q_d = float(q_ref(t[k])[0][0])               # (5.2)
            rows += [{6 * k: 1.0}, {6 * k: -1.0}]
            rhs += [q_d + tol, -(q_d - tol)]
    return _LP(N, nv, (nx, iu1, iu2, ig, iP), eq_rows, beq, rows, rhs, bounds)


def tightened_peak_bound(pp: Mapping, cp: Mapping, limit: float, tol: float = 2e-2,
                         t_on: float = 1.0, t_end: float = 1.3, dt: float = 0.01,
                         windup_gap: float | None = None,
                         start: Start | None = None) -> float | None:
    """A lower bound on the peak torque that needs no assumed position range, to decide
    whether any input within +/-``limit`` does it: inf if none does, a bound > limit proves the
    same, None if this bound cannot tell (the positions reach outside [0, pi]).

    Suppose an input with |u_i| <= limit keeps |e_L| <= tol on [t_on, t_end]. Whatever q does,
    |G| <= m g L, so its positions lie in [lo_k, hi_k] = min / max of q_k over the program with
    |u_i| <= limit and |g| <= m g L (2 (N + 1) linear programs; infeasible: no such input). If
    every range lies inside [0, pi], sin is concave over it, so that trajectory is a feasible
    point of the relaxation over the ranges (the interval's mid position lies between the means
    of its end ranges), with P <= limit; the least P of that relaxation (no limit on u) is then
    a lower bound on max |u_i|, and a value above the limit contradicts the supposition. Inputs
    and gravity are held over dt (10 ms: the figure changes by < 0.1 N m at 5 ms, see
    docs/design.md section 4)."""
    lp = _assemble(pp, cp, tol, t_on, t_end, dt, ('any',), windup_gap, start)
    iP = lp.idx[4]
    lp.bounds[iP] = (0.0, limit)
    N = lp.N
    q = np.empty((2, N + 1))
    for k in range(N + 1):
        for side, sign in ((0, 1.0), (1, -1.0)):
            c = np.zeros(lp.nv)
            c[6 * k] = sign
            res = lp.solve(c)
            if res is None:
                return float('inf')
            q[side, k] = sign * res.fun
    if q[0].min() < 0.0 or q[1].max() > np.pi:
        return None
    ranges = ('range', 0.5 * (q[0, :-1] + q[0, 1:]), 0.5 * (q[1, :-1] + q[1, 1:]))
    relaxed = _assemble(pp, cp, tol, t_on, t_end, dt, ranges, windup_gap, start)
    res = relaxed.solve(relaxed.peak_objective())
    return float('inf') if res is None else float(res.fun)


@dataclass
class StartVerdict:
    """What the bounds say of one plant's start-up, against the torque limit ``limit``."""

    limit: float            # [N m]
    low: float              # lower bound on the peak torque of any input [N m] (inf: none does)
    peak: float             # peak of the input found [N m]
    err: float              # its max |e_L| on [t_on, t_end], on the plant [rad]
    tol: float              # the |e_L| asked [rad]
    range_free: float | None = None   # tightened_peak_bound, where it was needed and can tell
    range_free_tried: bool = False

    @property
    def achieved(self) -> float:
        """The input's peak if it keeps |e_L| <= tol, else inf."""
        return self.peak if self.err <= self.tol else math.inf

    @property
    def feasible(self) -> bool:
        """An input within the limit does it."""
        return self.achieved <= self.limit

    @property
    def impossible(self) -> bool:
        """No input within the limit does it."""
        return self.low > self.limit


def start_verdict(pp: Mapping, cp: Mapping, tol: float = 2e-2,
                  windup_gap: float | None = None, t_on: float = 1.0, t_end: float = 1.3,
                  q_range: tuple[float, float] | None = None,
                  start: Start | None = None) -> StartVerdict:
    """:func:`peak_torque_bound` and :func:`achievable_start` for one plant, and where they
    leave it undecided (bound <= limit < input found) :func:`tightened_peak_bound`; the limit
    is the plant's smaller ``torque_limit_Nm``. The other arguments are theirs (default: the
    start-up from the initial state, |e_L| <= tol on [1, 1.3] s). ValueError for a plant the
    bound does not cover (not a single link with the 'sin' convention)."""
    limit = min(pp['torque_limit_Nm'])
    window = dict(t_on=t_on, t_end=t_end, windup_gap=windup_gap, start=start)
    low = peak_torque_bound(pp, cp, tol, q_range=q_range, **window)
    peak, err, _ = achievable_start(pp, cp, tol, q_range=q_range, **window)
    v = StartVerdict(limit, low, peak, err, tol)
    if low <= limit < v.achieved:
        v.range_free_tried = True
        v.range_free = tightened_peak_bound(pp, cp, limit, tol, **window)
        if v.range_free is not None:
            v.low = max(low, v.range_free)
    return v


def verdict_line(name: str, v: StartVerdict) -> str:
    """One printed line of plant ``name``'s verdict: the bound, the input found and, where it was
    needed, the range-free bound."""
    tight = ''
    if v.range_free_tried:
        tight = ('   range-free bound: cannot tell' if v.range_free is None
                 else f'   range-free bound >= {v.range_free:7.2f} N m')
    return (f'  {name:16s} >= {v.low:7.2f} N m   achieved {v.peak:7.2f} N m '
            f'(max |e_L| {v.err:.4f} rad{"" if v.err <= v.tol else ", not within tol"}){tight}')


def _matrix(rows, nv):
    from scipy import sparse
    r = [i for i, row in enumerate(rows) for _ in row]
    c = [j for row in rows for j in row]
    v = [x for row in rows for x in row.values()]
    return sparse.csr_matrix((v, (r, c)), shape=(len(rows), nv))


def main(argv=None) -> int:
    from rlfj_sim.verdicts import add_plant_arguments, chosen_plants, print_verdicts
    ap = argparse.ArgumentParser(prog='startup_bound', description=__doc__.splitlines()[0])
    add_plant_arguments(ap)
    ap.add_argument('--tol', type=float, default=2e-2, help='|e_L| bound from t_on [rad]')
    ap.add_argument('--windup-gap', type=float, default=None, metavar='RAD',
                    help='also keep |z_1 - z_2| <= RAD (0: the equal windups of the paper\'s '
                         'cascade, (3.7)); default: windups free')
    args = ap.parse_args(argv)
    chosen = chosen_plants(args, 'startup_bound')
    if chosen is None:
        return 2
    _, cp, plants = chosen
    gap = args.windup_gap
    print(f'peak rotor torque to keep |e_L| <= {args.tol:g} rad on [1, 1.3] s from the '
          'initial state: lower bound (any input) and an input that does it (checked on the '
          'plant)' + ('' if gap is None else f'; windups within {gap:g} rad of each other'))
    verdict = partial(start_verdict, cp=cp, tol=args.tol, windup_gap=gap)
    return 2 if print_verdicts(verdict, plants, args.workers, 'startup_bound') is None else 0


if __name__ == '__main__':
    sys.exit(main())
