"""The per-sample arithmetic of the robust laws, compiled: :func:`step` of
:class:`~rlfj_control.core.law.ModelDerivativeLaw` (derivative modes 'model', 'corrected') and
:func:`paper_step` of :class:`~rlfj_control.core.law.RobustLaw` (the paper's 'zero'; RobustLaw
keeps its float path for one joint, which reproduces the paper's runs, see its docstring).

Why compiled: one sample of the 'model' law evaluates u_L (3.15) at 9 points (nested central
differences along the state velocity, for u_L_dot and u_eta_dot) and u_eta_i at 3, each a few
dozen operations on arrays of n entries. In numpy that was ~300 calls of ~1 us of overhead
each, 290-370 us a sample here whatever n (issue 5's target is 30 us for n = 1, 100 us for
n = 7); compiled with numba it is the arithmetic alone.

What a compiled sample costs, and why the code looks as it does: not the arithmetic, but
numba's own overheads. A call of a non-inlined helper passes every array argument with a
reference count (increment and decrement) and each small temporary array (``a * b``) is a
heap allocation; the first version (expressions on arrays, helpers called) spent about
22 us of a 64 us sample (n = 1) in here. Now every level writes into scratch rows that
:func:`step` allocates once per call (``N_WL``, ``N_WE``, ``N_WS``), the elementwise
expressions are loops over joints, and the small helpers are inlined (``inline='always'``;
also ``_u_L`` and ``_link_residual``, the ones inside the 9-point stencil): about 10 us for
n = 1 and for n = 7 (the kernel's self time in the profile that
``python -m benchmarks.run --only law`` prints). Inlining ``_pairwise`` as well tripled the
compile time (70 s) for no measurable gain, so it is not inlined.

Same numbers: every expression is the one the numpy law evaluated, in the same order (the
order matters: the law differentiates its own functions numerically, which magnifies a
change of 1e-16 to 1e-5 N m in u_m). Sums over joints are numpy's pairwise summation
(:func:`_pairwise`, numpy's ``add.reduce``, checked against it for 1 to 1000 terms), so a
single link gives bitwise the numbers of the numpy implementation this replaced. The 2-link arm's
M(q)^-1 is a 2 x 2 solve (:func:`_forward`), not LAPACK's: equal to rounding.

Caching: the entry points (:func:`step`, :func:`paper_step`, :func:`acc_hat`,
:func:`reference`, :func:`plan_segments`) are cached on disk with the helpers they call
compiled into them; the helpers are not cached themselves (numba 0.68 crashed loading from
its cache a helper first compiled as a callee and then called from Python), so a Python call
of one (``soft_limit``, ``cutoff``) compiles it anew.

The paper's law (:func:`paper_step`): its numpy form took 95-107 us a sample for n = 7 (26
norms, each a BLAS dot); compiled, about 21 us. Its helpers are not inlined: inlining them
took its compile time from 8 to 27 s for no measurable gain. Its sums of squares are numpy's
pairwise sums, not BLAS's ddot: for n > 1 one run's numbers moved in the last bit (1e-15
relative); batches of one joint (the tuner's) are bitwise as before.

Layout: a batch of B runs (flattened batch axes; one run is B = 1) of n joints; per-actuator
arrays (2, n); the gains per run. The link model is (kind, convention, params):
``SINGLE`` params = [m L^2 (n), m g L (n), g], ``TWO`` params = [theta (7), g] of
:class:`~rlfj_control.core.model.TwoLink`. Everything here is ROS-free and numpy-only in
its interface; :mod:`rlfj_control.core.law` builds the arguments once per law.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

# numba caches compiled code next to this file; where that is not writable (a system
# install), in the user's cache folder. Set before numba is imported.
if not os.access(Path(__file__).parent, os.W_OK):
    os.environ.setdefault('NUMBA_CACHE_DIR',
                          str(Path.home() / '.cache' / 'rlfj_control' / 'numba'))

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

SINGLE, TWO = 0, 1          # link model kinds
SIN, COS = 0, 1             # gravity conventions


# --- arithmetic helpers -------------------------------------------------------------------
@njit(inline='always')
def _pw_block(a, lo, n):
    """numpy's pairwise sum of a[lo:lo + n], n <= 128 (umath loops: 8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit
def _half(n):
    """Where numpy's pairwise sum splits n > 128 terms."""
    n2 = n // 2
    return n2 - n2 % 8


@njit
def _pairwise(a, lo, n):
    """numpy's pairwise sum of a[lo:lo + n]: blocks of up to 128 terms, the two halves added
    above. Its recursion runs on an explicit stack (numba cannot cache a recursive function):
    each frame is a range (lo, n) and, once its left half is summed, that half's value."""
    if n <= 128:
        return _pw_block(a, lo, n)
    f_lo = np.empty(64, np.int64)
    f_n = np.empty(64, np.int64)
    f_left = np.empty(64)
    f_done = np.zeros(64, np.bool_)         # left half summed
    top = 0
    f_lo[0], f_n[0] = lo, n
    while True:
        if f_n[top] > 128:                   # a new range: descend into its left half
            top += 1
            f_lo[top], f_n[top], f_done[top] = f_lo[top - 1], _half(f_n[top - 1]), False
            continue
        val = _pw_block(a, f_lo[top], f_n[top])
        top -= 1
        while True:                          # hand the value up
            if top < 0:
                return val
            if not f_done[top]:              # a left half: go on with the right one
                f_left[top], f_done[top] = val, True
                n2 = _half(f_n[top])
                top += 1
                f_lo[top], f_n[top], f_done[top] = f_lo[top - 1] + n2, f_n[top - 1] - n2, False
                break
            val = f_left[top] + val          # a right half: this range is summed
            top -= 1


@njit(inline='always')
def _sumsq(y, tmp):
    """np.add.reduce(y * y) of a 1-D y, bit for bit, squares written to tmp (may be y)."""
    n = y.size
    for i in range(n):
        tmp[i] = y[i] * y[i]
    return _pairwise(tmp, 0, n)


@njit(inline='always')
def _ns(y, sigma, tmp):
    """||y||_s (3.45): sqrt(y^T y + sigma); tmp (>= y.size) scratch, may be y."""
    return math.sqrt(_sumsq(y, tmp) + sigma)


@njit(inline='always')
def _ns_prod(a, b, sigma, tmp):
    """||a b||_s (3.45) of the elementwise product, without allocating (tmp scratch)."""
    for i in range(a.size):
        tmp[i] = a[i] * b[i]
    return _ns(tmp[:a.size], sigma, tmp)


@njit(inline='always')
def _robust_gain(y, rho, eps, slope_max, sigma, root_sigma, tmp):
    """The scalar rho^2 / (rho ||y||_m + eps + rho^2 / s_max) of :func:`_robust` (tmp
    scratch)."""
    rr = rho * rho
    den = rho * (math.sqrt(_sumsq(y, tmp) + sigma) - root_sigma) + eps
    if slope_max > 0.0:
        den = den + rr / slope_max
    return rr / den


@njit
def _robust(y, rho, eps, slope_max, sigma, root_sigma):
    """y rho^2 / (rho ||y||_m + eps + rho^2 / s_max) (3.44) with the slope cap of
    ModelDerivativeLaw (s_max <= 0: no cap)."""
    return y * _robust_gain(y, rho, eps, slope_max, sigma, root_sigma, np.empty(y.size))


@njit(inline='always')
def soft_limit(x, limit):
    """x / (1 + (x / L)^4)^(1/4): smooth, odd, |.| < L, x to within (x / L)^4 / 4 relative for
    |x| << L (2.5e-4 at x = 0.18 L); identity for L <= 0. Floats or arrays."""
    if limit <= 0.0:
        return x
    y = x * (1.0 / limit)
    y2 = y * y
    return x / np.sqrt(np.sqrt(1.0 + y2 * y2))


@njit(inline='always')
def cutoff(s):
    """psi(s) = (1 - s)^5 (1 + 5 s + 10 s^2 + 10 s^3) on [0, 1] (0 after): psi, psi', psi''.

    psi(0) = 1, psi'(0) = 0, psi''(0) = -10, third derivative 0 at s = 0, and every derivative
    up to the 4th vanishes at s = 1 (the torque, which sees the 4th derivative of the
    reference, stays continuous). Among (1 - s)^5 (1 + 5 s + c2 s^2 + c3 s^3) this shape
    (c2 = c3 = 10) gave the smallest nominal open-loop rotor torque for the paper's start
    (23 N m peak at T = 1 s, against 77 N m for c2 = c3 = 0), docs/design.md.

    For s < 0 the polynomial continues (not clipped at psi(0)): the derivative stencils of a
    sample at the start-up's first instant reach h before it, and a clipped psi would put a
    jump of 30 de_L(t0) / T^2 into the third derivative of the reference there, which the
    nested differences of u_m turned into a 250 N m one-sample kick at the 'corrected' re-plan.
    Floats or arrays."""
    s = np.minimum(s, 1.0)
    u = 1.0 - s
    u3 = u * u * u
    u4 = u3 * u
    P = 1.0 + s * (5.0 + s * (10.0 + 10.0 * s))
    dP = 5.0 + s * (20.0 + 30.0 * s)
    ddP = 20.0 + 60.0 * s
    return u4 * u * P, u4 * (u * dP - 5.0 * P), u3 * (20.0 * P - 10.0 * u * dP + u * u * ddP)


@njit
def plan_segment(snap, knots, s):
    """E and its first four derivatives at one s of the snap plan with knot values ``knots``
    (:func:`rlfj_control.core.startup.knot_values`; no end conditions imposed: also the basis
    of the design LP): the polynomial of the knot interval of s (the first one for s < 0)."""
    n = snap.size
    ds = 1.0 / (n - 1)
    k = min(max(int(math.floor(s / ds)), 0), n - 2)
    x = s - k * ds
    P, V, A, J = knots[k, 0], knots[k, 1], knots[k, 2], knots[k, 3]
    a = snap[k]
    b = (snap[k + 1] - a) / ds
    x2 = x * x
    x3 = x2 * x
    return (P + V * x + A * x2 / 2 + J * x3 / 6 + a * x2 * x2 / 24 + b * x2 * x3 / 120,
            V + A * x + J * x2 / 2 + a * x3 / 6 + b * x2 * x2 / 24,
            A + J * x + a * x2 / 2 + b * x3 / 6,
            J + a * x + b * x2 / 2,
            a + b * x)


@njit(cache=True)
def plan_segments(snap, knots, s):
    """:func:`plan_segment` at every s of a 1-D array: (5, K)."""
    out = np.empty((5, s.size))
    for k in range(s.size):
        out[0, k], out[1, k], out[2, k], out[3, k], out[4, k] = plan_segment(snap, knots, s[k])
    return out


@njit
def _plan(snap, knots, s):
    """(E, E', E'') of :class:`~rlfj_control.core.startup.SnapPlan` at one s: 0 for s >= 1."""
    if s >= 1.0:
        return 0.0, 0.0, 0.0
    E, E1, E2, _, _ = plan_segment(snap, knots, s)
    return E, E1, E2


# --- the nominal link model (2.1) at one point ----------------------------------------------
@njit(inline='always')
def _f(conv, x):
    return math.sin(x) if conv == SIN else math.cos(x)


@njit(inline='always')
def _two_link(conv, lp, q, dq):
    """M(q) (m00, m01, m11), V_m(q, dq) (v00, v01, v10; v11 = 0) and G(q) (g0, g1) of
    :class:`~rlfj_control.core.model.TwoLink`, lp = [theta (7), g]."""
    th, g = lp, lp[7]
    c2 = math.cos(q[1])
    h = th[3] * math.sin(q[1])
    f1, f12 = _f(conv, q[0]), _f(conv, q[0] + q[1])
    return (th[0] + th[1] + th[2] + 2.0 * th[3] * c2, th[2] + th[3] * c2, th[2],
            -h * dq[1], -h * (dq[0] + dq[1]), h * dq[0],
            g * ((th[4] + th[5]) * f1 + th[6] * f12), g * th[6] * f12)


@njit(inline='always')
def _mv(kind, conv, lp, q, dq, v, a, out):
    """M(q) a + V_m(q, dq) v + G(q) (3.4) of the nominal links, written to out (n)."""
    n = q.size
    if kind == SINGLE:
        for j in range(n):
            out[j] = lp[j] * a[j] + lp[n + j] * _f(conv, q[j])
        return out
    m00, m01, m11, v00, v01, v10, g0, g1 = _two_link(conv, lp, q, dq)
    out[0] = (m00 * a[0] + m01 * a[1]) + (v00 * v[0] + v01 * v[1]) + g0
    out[1] = (m01 * a[0] + m11 * a[1]) + (v10 * v[0] + 0.0 * v[1]) + g1
    return out


@njit(inline='always')
def _forward(kind, conv, lp, q, dq, tau, out):
    """Link acceleration M^-1 (tau - V_m dq - G) (3.42) of the nominal links, written to
    out (n)."""
    n = q.size
    if kind == SINGLE:
        for j in range(n):
            out[j] = (tau[j] - lp[n + j] * _f(conv, q[j])) / lp[j]
        return out
    m00, m01, m11, v00, v01, v10, g0, g1 = _two_link(conv, lp, q, dq)
    b0 = tau[0] - (v00 * dq[0] + v01 * dq[1]) - g0
    b1 = tau[1] - (v10 * dq[0] + 0.0 * dq[1]) - g1
    det = m00 * m11 - m01 * m01                   # M is symmetric positive definite
    out[0] = (m11 * b0 - m01 * b1) / det
    out[1] = (m00 * b1 - m01 * b0) / det
    return out


@njit(inline='always')
def _link_residual(kind, conv, lp, delta, q, dq, v, a, sigma, sigma_y, tmp):
    """|| sqrt(Y^2 + sigma_y) delta ||_s (sigma) of
    :func:`rlfj_control.core.bounds.link_residual`: the bound of the link model's residual; each
    row of Y summed term by term in order (tmp (n) scratch)."""
    n = q.size
    p = delta.size
    if kind == SINGLE:
        for j in range(n):
            acc = 0.0
            for k in range(p):
                if k == j:
                    y = a[j]
                elif k == n + j:
                    y = lp[2 * n] * _f(conv, q[j])
                else:
                    y = 0.0
                term = math.sqrt(y * y + sigma_y) * delta[k]
                acc = term if k == 0 else acc + term
            tmp[j] = acc
    else:
        g = lp[7]
        c2, s2 = math.cos(q[1]), math.sin(q[1])
        g1, g12 = g * _f(conv, q[0]), g * _f(conv, q[0] + q[1])
        Y = np.zeros((2, 7))
        Y[0, 0] = Y[0, 1] = a[0]
        Y[0, 2] = Y[1, 2] = a[0] + a[1]
        Y[0, 3] = (2 * c2 * a[0] + c2 * a[1]
                   - s2 * dq[1] * v[0] - s2 * (dq[0] + dq[1]) * v[1])
        Y[1, 3] = c2 * a[0] + s2 * dq[0] * v[0]
        Y[0, 4] = Y[0, 5] = g1
        Y[0, 6] = Y[1, 6] = g12
        for j in range(2):
            acc = 0.0
            for k in range(7):
                term = math.sqrt(Y[j, k] * Y[j, k] + sigma_y) * delta[k]
                acc = term if k == 0 else acc + term
            tmp[j] = acc
    return math.sqrt(_sumsq(tmp, tmp) + sigma)


@njit(inline='always')
def _acc_at(kind, conv, lp, Kbar, q, dq, z, residual, tau, out):
    """ddq_hat = M^-1 (K_bar_1 z_1 + K_bar_2 z_2 - V_m dq - G) (3.42) + residual at one point,
    z (2, n), written to out (n); tau (n) scratch."""
    for j in range(q.size):
        tau[j] = Kbar[0, j] * z[0, j] + Kbar[1, j] * z[1, j]
    _forward(kind, conv, lp, q, dq, tau, out)
    for j in range(q.size):
        out[j] = out[j] + residual[j]


@njit(cache=True)
def acc_hat(kind, conv, lp, Kbar, q, dq, z, residual):
    """Nominal link acceleration (3.42) at windups z (B, 2, n), plus ``residual`` (B, n) (the
    measured one of derivative_mode 'corrected', else zeros); q, dq (B, n)."""
    out = np.empty_like(q)
    tau = np.empty(q.shape[1])
    for b in range(q.shape[0]):
        _acc_at(kind, conv, lp, Kbar, q[b], dq[b], z[b], residual[b], tau, out[b])
    return out


# --- the reference q_d' = q_d - e_s (5.2) with the start-up blend -------------------------------
@njit(inline='always')
def _reference(t, j, traj, blend, t0, T, start, plan, snap, knots):
    """(q_d', dq_d', ddq_d') of joint j at time t. traj (5, n): a, w, c, a w, -a w^2;
    start (4, n): e0, de0, a0, j0 of this run."""
    wt = traj[1, j] * t
    s, c = math.sin(wt), math.cos(wt)
    q_d = traj[0, j] * s + traj[2, j]
    dq_d = traj[3, j] * c
    ddq_d = traj[4, j] * s
    if not blend:
        return q_d, dq_d, ddq_d
    tau = t - t0
    e0, de0, a0, j0 = start[0, j], start[1, j], start[2, j], start[3, j]
    c2 = (0.0 if plan else a0) + 10.0 * e0 / T ** 2     # psi''(0) = -10
    c3 = j0 + 30.0 * de0 / T ** 2                       # third derivative of psi at 0: 0
    p0 = e0 + tau * (de0 + tau * (0.5 * c2 + tau * c3 / 6.0))
    p1 = de0 + tau * (c2 + 0.5 * c3 * tau)
    p2 = c2 + c3 * tau
    f0, f1, f2 = cutoff(tau / T)
    f1 = f1 / T
    f2 = f2 / (T * T)
    e_s = p0 * f0
    de_s = p1 * f0 + p0 * f1
    dde_s = p2 * f0 + 2.0 * p1 * f1 + p0 * f2
    if plan:                                    # 'snap': the a0 part is a0 T^2 E(tau / T)
        E, E1, E2 = _plan(snap, knots, tau / T)
        e_s = e_s + a0 * (T * T) * E
        de_s = de_s + a0 * T * E1
        dde_s = dde_s + a0 * E2
    return q_d - e_s, dq_d - de_s, ddq_d - dde_s


@njit(cache=True)
def reference(times, traj, blend, t0, T, start, plan, snap, knots):
    """(q_d', dq_d', ddq_d'), each (K, n), at the times (K,) for one run's start (4, n)."""
    K, n = times.size, traj.shape[1]
    out = np.empty((3, K, n))
    for k in range(K):
        for j in range(n):
            out[0, k, j], out[1, k, j], out[2, k, j] = _reference(
                times[k], j, traj, blend, t0, T, start, plan, snap, knots)
    return out


# --- the law at one point, level by level --------------------------------------------------------
# Arguments shared by the levels (built once per law by rlfj_control.core.law):
#   flags  (kind, conv, ff_error_terms, blend, plan, has_xI, rho_derivative_error)
#   c      float64 [sigma, root_sigma, kTL, TLb sqrt n, TmB sqrt n, rel_K, m_L, s_max_L,
#          s_max_eta, s_max_pi, 2 windup_limit, windup_rate_limit, t0, startup_s, t_k, k_I_L,
#          h, d, sigma_Y (regressor_sigma), command limit of actuator 1, of actuator 2
#          (0: none)]
#   lp, traj (5, n), two_inv_KT (n), delta (p), snap, knots (N, 4)
#   act    (11, 2, n): inv_gamma, K_bar, J, B, gamma K_bar, J / gamma, dK_bar, dJ, dB,
#          gamma dK_bar, dJ / gamma (nominal actuators and residual bounds)
#   ju     (2, 2): max_j J_U, max_j J_U / gamma per actuator
#   gains  (11,) of this run: alpha, k_L gamma_2, eps_L, k_eta_i gamma_2, k_pi_i gamma_2,
#          eps_eta_i, eps_pi_i
#   start  (4, n), x_I (n), residual (n) of this run
(SIGMA, ROOT, KTL, TLB, TMB, RELK, ML, S0, S1, S2, WL2, WRL, T0, TS, TK, KI, H, D, SIGY,
 LIM) = range(20)
N_CONSTS = LIM + 2              # c[LIM], c[LIM + 1]: command limits of actuators 1, 2 [N m]
# rows of step()'s output, per run: actuator pairs at U_M, ETA, U_ETA, PI, then one row each
U_M, ETA, U_ETA, PI, R_L, U_L, Q_D, DQ_D, E_L, DE_L = 0, 2, 4, 6, 8, 9, 10, 11, 12, 13
N_OUT = 14


# Scratch rows (n each) of the levels, allocated once per call of step():
#   _u_L:   e, de, a, v, dq_d, ddq_d, a - residual, w_full, w_hat, tmp, tmp
#   _u_eta: z_1, z_2, tau, ddq_hat, DQ, q + s dq, du_L, r_L, r_L (stencil points), tmp
#   step:   z_1, z_2, dz_1, dz_2, q_m1, q_m2, dq_m1, dq_m2, tau, ddq_hat, DQ, q + s dq,
#           QM_1, QM_2, du_eta_1, du_eta_2, eta (dummy), eta (dummy), tmp
N_WL, N_WE, N_WS = 11, 10, 19


@njit(inline='always')
def _u_L(t, q, dq, flags, c, lp, traj, two_inv_KT, delta, snap, knots, gains, start, x_I,
         residual, w, u_out, r_out):
    """u_L (to u_out), r_L (to r_out) and rho_L (returned) at one point (t, q, dq): (3.2),
    (3.4), (3.15), (3.17) with the nominal feedforward and the residual bound of
    ModelDerivativeLaw; w (N_WL, n) scratch."""
    kind, conv, ff, blend, plan, has_xI = (flags[0], flags[1], flags[2], flags[3], flags[4],
                                           flags[5])
    n = q.size
    alpha = gains[0]
    e, de, a, v, dq_d, ddq_d, am, w_full, w_hat, tmp, tmp2 = (
        w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10])
    for j in range(n):
        q_dj, dq_d[j], ddq_d[j] = _reference(t, j, traj, blend, c[T0], c[TS], start, plan,
                                             snap, knots)
        e[j] = q_dj - q[j]
        de[j] = dq_d[j] - dq[j]
        r_out[j] = alpha * e[j] + de[j]                                    # (3.2)
        a[j] = ddq_d[j] + alpha * de[j]
        v[j] = dq_d[j] + alpha * e[j]
        am[j] = a[j] - residual[j]
    sigma = c[SIGMA]
    _mv(kind, conv, lp, q, dq, v, am, w_full)                              # (3.4), nominal
    if ff:
        w_hat = w_full
        known = 0.0
    else:       # feed forward the desired trajectory only; M alpha de_L etc. left to v_L
        for j in range(n):
            am[j] = ddq_d[j] - residual[j]
        _mv(kind, conv, lp, q, dq, dq_d, am, w_hat)
        for j in range(n):
            tmp[j] = w_full[j] - w_hat[j]
        known = _ns(tmp, sigma, tmp)
    rho = (_link_residual(kind, conv, lp, delta, q, dq, v, a, sigma, c[SIGY], tmp) + known
           + c[TLB]
           + c[RELK] * _ns(w_full, sigma, tmp2))
    gain = _robust_gain(r_out, rho, gains[2], c[S0], sigma, c[ROOT], tmp)   # v_L = r_L gain
    tau = t - c[TK]
    for j in range(n):
        u = two_inv_KT[j] * w_hat[j] + (gains[1] * r_out[j] + 2.0 * (r_out[j] * gain)) / c[KTL]
        if has_xI:      # + k_I x_I, x_I to second order in tau = t - t_k at the point
            u = u + c[KI] * (x_I[j] + tau * e[j] - 0.5 * tau * tau * de[j])
        u_out[j] = soft_limit(u, c[WL2])                                   # (3.15), (3.17)
    return rho


@njit(inline='always')
def _stencil(k, h, d, dq, ddq, DQ):
    """Row k of the derivative stencil around (t, q, dq): the step s along the state velocity
    (1, dq, ddq) (0, +h, -h, then 0), returned, and the point's dq + s ddq, written to DQ, for
    rows 3 + 2 j and 4 + 2 j with +/- d on dq_j (the Jacobian in dq for
    rho_derivative_error)."""
    s = h if k == 1 else (-h if k == 2 else 0.0)
    for j in range(dq.size):
        DQ[j] = dq[j] + s * ddq[j]
    if k >= 3:
        DQ[(k - 3) // 2] += d if (k - 3) % 2 == 0 else -d
    return s


@njit(inline='always')
def _windups(qm, q, inv_g, z):
    """z_i = q_mi - q / gamma_i (3.5), qm and z (2, n)."""
    for i in range(2):
        for j in range(q.size):
            z[i, j] = qm[i, j] - q[j] * inv_g[i, j]


@njit
def _sq_jacobian(rows, d, tmp):
    """||d u / d dq||_F from the +/- d stencil rows (3 + 2 j, 4 + 2 j) of rows (m, n)."""
    n = rows.shape[1]
    for jo in range(n):
        for j in range(n):
            x = (rows[3 + 2 * j, jo] - rows[4 + 2 * j, jo]) / (2.0 * d)
            tmp[jo * n + j] = x * x
    return math.sqrt(_pairwise(tmp, 0, n * n))


@njit
def _u_eta(t, q, dq, qm, flags, c, lp, traj, two_inv_KT, delta, snap, knots, act, gains,
           start, x_I, residual, share, rate, wl, we, uL_all, eta, u_eta, rho_eta, jac_tmp):
    """u_eta (2, n), eta (2, n), rho_eta (2,) (written) and (rho_L, acc_err) (returned) at
    one point (t, q, dq, q_m): (3.7), (3.10) with u_L_dot by central differences along the
    state velocity (1, dq, ddq_hat), (3.15), with the shares s_i (2, n) of the point in (3.7),
    eta_i = 1/2 s_i u_L - z_i, and their rate (2, n) in its derivative (core/shares.py). u_L and
    r_L of the point are uL_all[0] and we[7] afterwards; wl, we, uL_all (m, n), jac_tmp (n^2)
    scratch."""
    kind, conv, jac = flags[0], flags[1], flags[6]
    n = q.size
    h, d, sigma = c[H], c[D], c[SIGMA]
    inv_g, Kbar, dKbar = act[0], act[1], act[6]
    z, tau, ddq_hat, DQ, Qs, duL, r, r_k, tmp = (we[0:2], we[2], we[3], we[4], we[5], we[6],
                                                 we[7], we[8], we[9])
    _windups(qm, q, inv_g, z)                                                 # (3.5)
    _acc_at(kind, conv, lp, Kbar, q, dq, z, residual, tau, ddq_hat)
    m = uL_all.shape[0]
    rho_L = 0.0
    for k in range(m):
        s = _stencil(k, h, d, dq, ddq_hat, DQ)
        for j in range(n):
            Qs[j] = q[j] + s * dq[j]
        rho_k = _u_L(t + s, Qs, DQ, flags, c, lp, traj, two_inv_KT, delta, snap, knots,
                     gains, start, x_I, residual, wl, uL_all[k], r if k == 0 else r_k)
        if k == 0:
            rho_L = rho_k
    u_L = uL_all[0]
    for j in range(n):
        duL[j] = (uL_all[1, j] - uL_all[2, j]) / (2.0 * h)
    acc_err = 0.0
    deriv_err = 0.0
    if jac:           # ||d u_L / d dq||_F ||ddq - ddq_hat|| (3.42)-(3.43)
        acc_err = (_ns_prod(dKbar[0], z[0], sigma, tmp) + _ns_prod(dKbar[1], z[1], sigma, tmp)
                   + c[TLB]
                   + _link_residual(kind, conv, lp, delta, q, dq, dq, ddq_hat, sigma, c[SIGY],
                                    tmp)
                   ) / c[ML]
        deriv_err = 0.5 * _sq_jacobian(uL_all, d, jac_tmp) * acc_err
    for i in range(2):
        for j in range(n):
            eta[i, j] = 0.5 * share[i, j] * u_L[j] - z[i, j]                   # (3.7)
        rho_eta[i] = deriv_err + _ns_prod(dKbar[i], r, sigma, tmp)
        gain = _robust_gain(eta[i], rho_eta[i], gains[7 + i], c[S1], sigma, c[ROOT], tmp)
        for j in range(n):                                  # (3.15), v_eta_i = eta_i gain
            u_eta[i, j] = soft_limit(0.5 * (share[i, j] * duL[j] + rate[i, j] * u_L[j])
                                     + Kbar[i, j] * r[j] + gains[3 + i] * eta[i, j]
                                     + eta[i, j] * gain, c[WRL])
    return rho_L, acc_err


@njit(cache=True)
def step(t, X, flags, c, lp, traj, two_inv_KT, delta, snap, knots, act, ju, gains, start,
         x_I, residual, share, out, out_rho):
    """One sample of ModelDerivativeLaw for B runs: X (6, B, n) = q, dq, q_m1, dq_m1, q_m2,
    dq_m2; gains (B, 11), start (B, 4, n), x_I, residual (B, n), share (B, 6, n): the shares
    s_1, s_2 of (3.7) at t, their rates and their curvatures (core/shares.py; 1, 1, 0, 0, 0, 0:
    the paper's split). Writes out (B, N_OUT, n), rows
    U_M..DE_L: u_m1, u_m2 (clipped to c[LIM], c[LIM + 1] where > 0), eta_1, eta_2, u_eta_1,
    u_eta_2, Pi_1, Pi_2, r_L, u_L, the paper's q_d and dq_d (5.2) at t, e_L = q_d - q and
    de_L = dq_d - dq; out_rho (B, 6): rho_L, rho_eta_1, rho_eta_2, rho_pi_1, rho_pi_2, ||x||
    (x = [r_L, eta_1, eta_2, Pi_1, Pi_2]). Allocates its scratch once."""
    kind, conv, jac = flags[0], flags[1], flags[6]
    q, dq, q_m1, dq_m1, q_m2, dq_m2 = X[0], X[1], X[2], X[3], X[4], X[5]
    B, n = q.shape
    h, d, sigma = c[H], c[D], c[SIGMA]
    inv_g, Kbar, J, Bm, gK, JoG, dJ, dB, gdK, dJoG = (act[0], act[1], act[2], act[3], act[4],
                                                      act[5], act[7], act[8], act[9], act[10])
    m = 3 + 2 * n if jac else 3
    wl, we, ws = np.empty((N_WL, n)), np.empty((N_WE, n)), np.empty((N_WS, n))
    uL_all, ueta_all = np.empty((m, n)), np.empty((m, 2, n))
    flat = np.empty(max(2 * n, n * n))
    rho_e = np.empty(2)
    sh, rt = np.empty((2, n)), np.empty((2, n))
    z, dz, qmb, dqmb, tau, ddq_hat, DQ, Qs, QM, du_eta, eta_k, tmp = (
        ws[0:2], ws[2:4], ws[4:6], ws[6:8], ws[8], ws[9], ws[10], ws[11], ws[12:14],
        ws[14:16], ws[16:18], ws[18])
    for b in range(B):
        qb, dqb, o = q[b], dq[b], out[b]
        qmb[0], qmb[1], dqmb[0], dqmb[1] = q_m1[b], q_m2[b], dq_m1[b], dq_m2[b]
        _windups(qmb, qb, inv_g, z)
        _windups(dqmb, dqb, inv_g, dz)
        _acc_at(kind, conv, lp, Kbar, qb, dqb, z, residual[b], tau, ddq_hat)
        a_err = 0.0
        for k in range(m):
            s = _stencil(k, h, d, dqb, ddq_hat, DQ)
            for i in range(2):
                for j in range(n):
                    QM[i, j] = (qmb[i, j] + s * dqmb[i, j] if k == 1 else
                                (qmb[i, j] - h * dqmb[i, j] if k == 2 else qmb[i, j]))
            for j in range(n):
                Qs[j] = qb[j] + s * dqb[j]
            for i in range(2):      # the shares at t + s: value, rate, curvature (share[b])
                for j in range(n):
                    sh[i, j] = share[b, i, j] + s * (share[b, 2 + i, j]
                                                     + 0.5 * s * share[b, 4 + i, j])
                    rt[i, j] = share[b, 2 + i, j] + s * share[b, 4 + i, j]
            rhoL, ae = _u_eta(t + s, Qs, DQ, QM, flags, c, lp, traj, two_inv_KT, delta, snap,
                              knots, act, gains[b], start[b], x_I[b], residual[b], sh, rt,
                              wl, we,
                              uL_all, o[ETA:ETA + 2] if k == 0 else eta_k, ueta_all[k], rho_e,
                              flat)
            if k == 0:
                o[R_L], o[U_L] = we[7], uL_all[0]
                out_rho[b, 0], out_rho[b, 1], out_rho[b, 2] = rhoL, rho_e[0], rho_e[1]
                a_err = ae
        u_eta = ueta_all[0]
        for i in range(2):
            for j in range(n):
                du_eta[i, j] = (ueta_all[1, i, j] - ueta_all[2, i, j]) / (2.0 * h)
        eta = o[ETA:ETA + 2]
        for i in range(2):
            jac_F = _sq_jacobian(ueta_all[:, i], d, flat) if jac else 0.0
            Pi = o[PI + i]
            for j in range(n):
                Pi[j] = u_eta[i, j] - dz[i, j]                                 # (3.11)
            rho_pi = (_ns_prod(dJ[i], du_eta[i], sigma, tmp) + ju[0, i] * jac_F * a_err
                      + _ns_prod(dB[i], dqmb[i], sigma, tmp)
                      + _ns_prod(gdK[i], z[i], sigma, tmp) + c[TMB]
                      + _ns_prod(dJoG[i], ddq_hat, sigma, tmp) + ju[1, i] * a_err)
            gain = _robust_gain(Pi, rho_pi, gains[b, 9 + i], c[S2], sigma, c[ROOT], tmp)
            lim = c[LIM + i]
            for j in range(n):
                w_hat = (J[i, j] * du_eta[i, j] + Bm[i, j] * dqmb[i, j] + gK[i, j] * z[i, j]
                         + eta[i, j] + JoG[i, j] * ddq_hat[j])              # (3.14), nominal
                u = w_hat + gains[b, 5 + i] * Pi[j] + Pi[j] * gain          # (3.15), v_pi_i
                if lim > 0.0:               # the actuator's rating (NaN stays NaN)
                    u = lim if u > lim else (-lim if u < -lim else u)
                o[U_M + i, j] = u
                o[U_ETA + i, j] = u_eta[i, j]
            out_rho[b, 3 + i] = rho_pi
        x2 = _sumsq(o[R_L], tmp)
        for i in range(2):
            for j in range(n):
                flat[i * n + j] = eta[i, j] * eta[i, j]
        x2 = x2 + _pairwise(flat, 0, 2 * n)
        for i in range(2):
            for j in range(n):
                flat[i * n + j] = o[PI + i, j] * o[PI + i, j]
        out_rho[b, 5] = math.sqrt(x2 + _pairwise(flat, 0, 2 * n))
    for j in range(n):                                  # the paper's q_d, dq_d (5.2) at t
        wt = traj[1, j] * t
        qd, dqd = traj[0, j] * math.sin(wt) + traj[2, j], traj[3, j] * math.cos(wt)
        for b in range(B):
            out[b, Q_D, j], out[b, DQ_D, j] = qd, dqd
            out[b, E_L, j], out[b, DE_L, j] = qd - q[b, j], dqd - dq[b, j]     # (3.1)


# --- the paper's law, derivative_mode 'zero' (RobustLaw) ----------------------------------------
# c of paper_step: sigma, sqrt(sigma), m_U, m_L, ||T_L|| bound, ||T_m|| bound, k_bar_TL and
# max_j J_Ui / Gamma_i of actuators 1, 2 (bounds.ModelBounds); gravity bound g_U |f(q)| with
# f the link's convention, or g_U itself (CONST_G, arms)
PS, PROOT, PMU, PML, PTL, PTM, PKTL, PJG = range(8)
N_PAPER_CONSTS = PJG + 2
CONST_G = 2


@njit
def _pnorm(y, smooth, m, c, tmp):
    """||y|| (3.17); with smooth norms ||y||_s (m False) or ||y||_m (m True) (3.45)."""
    ss = _sumsq(y, tmp)
    if not smooth:
        return ss ** 0.5
    return (ss + c[PS]) ** 0.5 - c[PROOT] if m else (ss + c[PS]) ** 0.5


@njit
def _pnorm_prod(a, b, smooth, m, c, tmp):
    """||a b|| of the elementwise product, as :func:`_pnorm` (tmp scratch)."""
    for j in range(a.size):
        tmp[j] = a[j] * b[j]
    return _pnorm(tmp[:a.size], smooth, m, c, tmp)


@njit
def _paper_rho(level, i, smooth, m, c, act, w):
    """rho_L (level 0), rho_eta_i (1), rho_pi_i (2) of bounds.rho_L, rho_eta, rho_pi with the
    norm of (smooth, m), from the rows of w: g_bound, acc_ref, r_L, z_1, z_2, dq_mi, eta_i."""
    g_bound, acc_ref, r, z, dq_m, eta, tmp = w[0], w[1], w[2], w[3:5], w[5], w[6], w[7]
    if level == 0:                                               # (3.18)
        return c[PMU] * _pnorm(acc_ref, smooth, m, c, tmp) + _pnorm(g_bound, smooth, m, c,
                                                                    tmp) + c[PTL]
    if level == 1:
        return _pnorm_prod(act[1, i], r, smooth, m, c, tmp)
    acc_bound = (_pnorm_prod(act[1, 0], z[0], smooth, m, c, tmp)
                 + _pnorm_prod(act[1, 1], z[1], smooth, m, c, tmp)
                 + _pnorm(g_bound, smooth, m, c, tmp) + c[PTL]) / c[PML]   # (3.43)
    return (_pnorm_prod(act[2, i], dq_m, smooth, m, c, tmp)
            + _pnorm_prod(act[3, i], z[i], smooth, m, c, tmp) + c[PTM]
            + _pnorm(eta, smooth, m, c, tmp) + c[PJG + i] * acc_bound)


@njit
def _paper_gain(y, eps, level, i, smooth, c, act, w):
    """(rho_s^2 / (rho_m ||y||_m + eps), rho_s): the factor of y in the robust term of (3.17)
    / (3.44), RobustLaw._term; Euclidean norms: rho_s = rho_m = rho, ||y||_m = ||y||."""
    rho_s = _paper_rho(level, i, smooth, False, c, act, w)
    rho_m = _paper_rho(level, i, smooth, True, c, act, w) if smooth else rho_s
    return rho_s * rho_s / (rho_m * _pnorm(y, smooth, smooth, c, w[7]) + eps), rho_s


@njit(cache=True)
def paper_step(t, X, conv, smooth, c, traj, act, g_U, gains, out, out_rho):
    """One sample of RobustLaw (the paper's (3.1)-(3.17), u_L_dot = u_eta_dot = 0) for B runs:
    X (6, B, n) = q, dq, q_m1, dq_m1, q_m2, dq_m2; act (4, 2, n): 1 / Gamma_i, K_bar_Ui, B_Ui,
    Gamma_i K_bar_Ui; gains (B, 11) as step()'s. Writes out (B, N_OUT, n) (rows U_M..DE_L of
    step(), u_m not clipped) and out_rho (B, 6) as step()."""
    B, n = X.shape[1], X.shape[2]
    w = np.empty((8, n))                    # g_bound, acc_ref, r_L, z_1, z_2, dq_mi, eta_i, tmp
    dz = np.empty((2, n))
    flat = np.empty(2 * n)
    for b in range(B):
        q, dq, o, g = X[0, b], X[1, b], out[b], gains[b]
        alpha = g[0]
        for j in range(n):
            wt = traj[1, j] * t
            s = math.sin(wt)
            q_d = traj[0, j] * s + traj[2, j]
            dq_d, ddq_d = traj[3, j] * math.cos(wt), traj[4, j] * s
            o[Q_D, j], o[DQ_D, j] = q_d, dq_d
            e, de = q_d - q[j], dq_d - dq[j]                                    # (3.1)
            o[E_L, j], o[DE_L, j] = e, de
            w[2, j] = alpha * e + de                                            # (3.2)
            o[R_L, j] = w[2, j]
            w[1, j] = ddq_d + alpha * de
            for i in range(2):                                                  # (3.5)
                w[3 + i, j] = X[2 + 2 * i, b, j] - q[j] * act[0, i, j]
                dz[i, j] = X[3 + 2 * i, b, j] - dq[j] * act[0, i, j]
            w[0, j] = g_U[j] if conv == CONST_G else g_U[j] * abs(_f(conv, q[j]))
        gain, rho_L = _paper_gain(w[2], g[2], 0, 0, smooth, c, act, w)
        for j in range(n):                                                      # (3.15)
            o[U_L, j] = (g[1] * w[2, j] + 2.0 * (w[2, j] * gain)) / c[PKTL]
        for i in range(2):
            for j in range(n):
                w[5, j] = X[3 + 2 * i, b, j]
                w[6, j] = 0.5 * o[U_L, j] - w[3 + i, j]                        # (3.7)
                o[ETA + i, j] = w[6, j]
            gain, rho_e = _paper_gain(w[6], g[7 + i], 1, i, smooth, c, act, w)
            for j in range(n):
                o[U_ETA + i, j] = g[3 + i] * w[6, j] + w[6, j] * gain           # (3.15)
                o[PI + i, j] = o[U_ETA + i, j] - dz[i, j]                       # (3.11)
            gain, rho_p = _paper_gain(o[PI + i], g[9 + i], 2, i, smooth, c, act, w)
            for j in range(n):
                o[U_M + i, j] = g[5 + i] * o[PI + i, j] + o[PI + i, j] * gain  # (3.15)
            out_rho[b, 1 + i], out_rho[b, 3 + i] = rho_e, rho_p
        out_rho[b, 0] = rho_L
        x2 = _sumsq(o[R_L], flat)
        x2 = x2 + (_sumsq(o[ETA], flat) + _sumsq(o[ETA + 1], flat))
        out_rho[b, 5] = (x2 + (_sumsq(o[PI], flat) + _sumsq(o[PI + 1], flat))) ** 0.5


_WARM = []


@njit(cache=True)
def actuator_rule(X, X1, u, inv_dt, coef, spread0, broken, driven):
    """The rule of :mod:`rlfj_control.core.actuator_check` over one sample period, for every
    actuator of every run: X, X1 (6, B, n) the states at its end and start, u (2, B, n) the
    command held over it, inv_dt 1 / its length; coef (8, 2, n) = J_hat, B_hat, Gamma,
    K_bar_hat, 1 / Gamma, and the weights of |A|, |Bt|, |C|; spread0 = T_m_bound + margin [N m].
    Writes broken (2, B, n): the command is not what the rotor got; driven (2, B, n): no torque
    at all is not either. Returns 1 if any is broken + 2 if any is driven."""
    found = 0
    for i in range(2):
        for b in range(X.shape[1]):
            for j in range(X.shape[2]):
                w, w1 = X[3 + 2 * i, b, j], X1[3 + 2 * i, b, j]
                tau = coef[3, i, j] * (X[2 + 2 * i, b, j] - X[0, b, j] * coef[4, i, j])
                tau1 = coef[3, i, j] * (X1[2 + 2 * i, b, j] - X1[0, b, j] * coef[4, i, j])
                A = coef[0, i, j] * (w - w1) * inv_dt
                Bt = coef[1, i, j] * 0.5 * (w + w1)
                C = coef[2, i, j] * 0.5 * (tau + tau1)
                spread = (coef[5, i, j] * abs(A) + coef[6, i, j] * abs(Bt)
                          + coef[7, i, j] * abs(C) + spread0)
                broken[i, b, j] = abs(u[i, b, j] - (A + Bt + C)) > spread
                driven[i, b, j] = abs(A + Bt + C) > spread
                found |= (1 if broken[i, b, j] else 0) | (2 if driven[i, b, j] else 0)
    return found


def warm_up() -> None:
    """Compile (or load from numba's cache) every entry point with the argument types the laws
    pass: about 30 s the first time on the 2-core machine of the README, 0.4 s to load once
    cached. scripts/setup.sh runs it after the build, and every compiled law (RobustLaw,
    ModelDerivativeLaw) at construction (once per process), so that no sample of a running
    loop waits for the compiler."""
    if _WARM:
        return
    _WARM.append(True)
    n = 1
    one = np.ones((1, n))
    flags = (SINGLE, SIN, 1, 1, 0, 0, 0)
    c = np.zeros(N_CONSTS)
    c[SIGMA], c[KTL], c[TS], c[H], c[D], c[SIGY] = 1e-2, 10.0, 1.0, 2e-5, 1e-5, 1e-2
    lp = np.ones(2 * n + 1)
    act = np.ones((11, 2, n))
    out, out_rho = np.empty((1, N_OUT, n)), np.empty((1, 6))
    step(0.0, np.ones((6, 1, n)), flags, c, lp, np.ones((5, n)), np.ones(n),
         np.ones(2 * n), np.zeros(3), np.zeros((3, 4)), act, np.ones((2, 2)), np.ones((1, 11)),
         np.zeros((1, 4, n)), np.zeros((1, n)), np.zeros((1, n)), np.ones((1, 6, n)), out,
         out_rho)
    acc_hat(SINGLE, SIN, lp, np.ones((2, n)), one.copy(), one.copy(), np.ones((1, 2, n)),
            np.zeros((1, n)))
    reference(np.zeros(1), np.ones((5, n)), True, 0.0, 1.0, np.zeros((4, n)), False,
              np.zeros(3), np.zeros((3, 4)))
    plan_segments(np.zeros(3), np.zeros((3, 4)), np.zeros(1))
    actuator_rule(np.ones((6, 1, n)), np.ones((6, 1, n)), np.ones((2, 1, n)), 1.0,
                  np.ones((8, 2, n)), 0.1, np.zeros((2, 1, n), np.bool_),
                  np.zeros((2, 1, n), np.bool_))
    c = np.ones(N_PAPER_CONSTS)
    paper_step(0.0, np.ones((6, 1, n)), SIN, True, c, np.ones((5, n)), np.ones((4, 2, n)),
               np.ones(n), np.ones((1, 11)), np.empty((1, N_OUT, n)), np.empty((1, 6)))
