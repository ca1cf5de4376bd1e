"""Design the snap-profile start-up plan (``startup_shape: snap``) by LP over the uncertainty box.

    python -m rlfj_control.tuning.startup_plan [--config config/robust.yaml] [--knots 40]
           [--limit-Nm 44] [--late-limit-Nm 30] [--tail-rad 0.01] [--plants 100] [--seed 101]
           [--compare | --oracle | --by-length L1,L2,... | --known NAME,...]

What the plan must do (rlfj_control.core.startup): the plant starts at zero windup, falling; the
law tracks q_d' = q_d - e_s, and along q_d' the rotor torques are fixed by the plant (inverse
dynamics of (2.1)-(2.3), both windups equal, z_i = 1/2 u_L as the cascade commands). A plan
whose torques stay within the limit on a plant is one the controller can follow there; one that
needs more saturates, and the cascade diverges (docs/design.md section 4). The snap profile is
shared by every plant (the controller does not know which it drives) and scaled by the measured
initial error acceleration a0.

Design plants: the corners of the config's box and ``--plants`` draws inside it (seed
``--seed``, not check_issue3's seed 3, whose plants and corners judge the result). Sequential
LP (the rotor torque is linear in the snap values but for sin q, linearised at each step, with
a trust region): minimise, summed over the plants, the excess of each plant's peak torque over
``--limit-Nm`` plus 5 x its excess over ``--late-limit-Nm`` after 0.97 s (the acceptance
allows the limit only before 1 s), subject to the plan ending at rest at T = ``startup_s`` and
|e_s| <= ``--tail-rad`` on [1 s, T] for every a0 of the box (the error acceptance starts at 1 s).
An L1 excess leaves the plants it cannot serve alone and keeps the others within the limits.

Prints the figures before and after, and the ``startup_snap`` line for the params file. Single
links with one joint only (the inverse dynamics used here); takes about a minute.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

from rlfj_control.core.bounds import Box
from rlfj_control.core.law import _cutoff
from rlfj_control.core.startup import derivatives, end_conditions, knot_values

LATE_S = 0.97           # the torque after this is held to --late-limit-Nm
LATE_WEIGHT = 5.0
GRID = 401              # time points of the inverse dynamics on [0, T]
KNOTS = 40              # snap values of a plan (--knots)
LIMIT_NM = 44.0         # the torque target of the design (--limit-Nm) [N m]
LATE_LIMIT_NM = 30.0    # ... after LATE_S (--late-limit-Nm) [N m]
TAIL_RAD = 0.01         # |e_s| on [1 s, startup_s] (--tail-rad) [rad]


def design_plants(pp: dict, box: Box, count: int, seed: int) -> list[dict]:
    """The box's corners and ``count`` plants drawn in it, as plant parameter sets."""
    from rlfj_sim.check_issue3 import corner_plants, random_plants
    return [p for _, p, _ in corner_plants(pp, box) + random_plants(pp, count, seed, box)]


def times_psi(m: int, t: np.ndarray, T: float) -> list:
    """tau^m / m! psi(tau / T) and its first four derivatives on the grid t (the third and
    fourth by differences of the second)."""
    f = [np.asarray(v) / T ** k for k, v in enumerate(_cutoff(t / T))]
    c = [t ** m / math.factorial(m), t ** (m - 1) / math.factorial(m - 1),
         t ** (m - 2) / math.factorial(m - 2)]
    out = [c[0] * f[0], c[1] * f[0] + c[0] * f[1], c[2] * f[0] + 2 * c[1] * f[1] + c[0] * f[2]]
    out.append(np.gradient(out[2], t, edge_order=2))
    out.append(np.gradient(out[3], t, edge_order=2))
    return out


class Problem:
    """Rotor torques along the plan of every plant, and their Jacobian in the snap values."""

    def __init__(self, pp: dict, cp: dict, plants: list[dict], knots: int) -> None:
        if pp['model'] != 'single_link' or len(pp['joints']) != 1:
            raise SystemExit('startup_plan: a single link with one joint only (the inverse '
                             f"dynamics here), the config has {pp['model']} with "
                             f"{len(pp['joints'])} joint(s)")
        self.T = T = cp['startup_s']
        if not T > 1.0 - 1e-9:
            raise SystemExit(f'startup_plan: startup_s must be >= 1 s, got {T:g}')
        self.t = np.linspace(0.0, T, GRID)
        s = self.t / T
        n = knots
        zero = np.zeros(n)
        self.affine = np.array(derivatives(zero, knot_values(zero), s))  # (5, G)
        basis = [np.array(derivatives(e, knot_values(e), s)) - self.affine for e in np.eye(n)]
        self.basis = np.stack(basis, axis=-1)                          # (5, G, N)
        scale = T ** (2.0 - np.arange(5))                              # d^k/dtau^k of T^2 E(s)
        self.affine *= scale[:, None]
        self.basis *= scale[:, None, None]
        a, w, c = cp['qd_amplitude_rad'][0], cp['qd_frequency_rad_s'][0], cp['qd_offset_rad'][0]
        t = self.t
        self.q_d = [c + a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t),
                    -a * w ** 3 * np.cos(w * t), a * w ** 4 * np.sin(w * t)]
        # the j0 part of e_s, as in the law: j0 tau^3 / 6 psi(tau / T)
        self.F = times_psi(3, t, T)
        self.plants = []
        q0, dq0 = pp['q0_rad'][0], pp['dq0_rad_s'][0]
        g = pp['gravity_mps2']
        sign = 1.0 if pp['gravity_convention'] == 'sin' else -1.0
        for p in plants:
            m, L = p['link_mass_kg'][0], p['link_length_m'][0]
            trig = math.sin(q0) if sign > 0 else math.cos(q0)
            dtrig = math.cos(q0) if sign > 0 else -math.sin(q0)
            acc = -g * trig / L                   # zero windup: the link falls
            jerk = -g * dtrig * dq0 / L
            self.plants.append(dict(
                M=m * L * L, mgL=m * g * L, sign=sign,
                J=np.array([p['J1_kgm2'][0], p['J2_kgm2'][0]]),
                B=np.array([p['B1_Nms_per_rad'][0], p['B2_Nms_per_rad'][0]]),
                K=np.array([p['K1_Nm_per_rad'][0], p['K2_Nm_per_rad'][0]]),
                a0=self.q_d[2][0] - acc, j0=self.q_d[3][0] - jerk))

    def a0_part(self, snap) -> list:
        """The a0 part of e_s per unit a0, T^2 E(tau / T), and four derivatives, on the grid."""
        return [self.affine[k] + self.basis[k] @ snap for k in range(5)]

    def e_s(self, snap, a0, j0):
        """e_s and its first four derivatives along the time grid."""
        return [a0 * part + j0 * self.F[k] for k, part in enumerate(self.a0_part(snap))]

    def torques(self, snap, jacobian: bool = False, a0_part: list | None = None):
        """(P, 2, G) rotor torques along the plan of ``snap`` (or, given ``a0_part``, along that
        a0 part); with ``jacobian`` also (P, 2, G, N)."""
        U, G = [], []
        part = self.a0_part(snap) if a0_part is None else a0_part
        for p in self.plants:
            e = [p['a0'] * part[k] + p['j0'] * self.F[k] for k in range(5)]
            q = [self.q_d[k] - e[k] for k in range(5)]
            M, mgL, KT = p['M'], p['mgL'], p['K'].sum()
            if p['sign'] > 0:
                tr, d1 = np.sin(q[0]), np.cos(q[0])
            else:
                tr, d1 = np.cos(q[0]), -np.sin(q[0])
            d2 = -tr
            z = (M * q[2] + mgL * tr) / KT
            dz = (M * q[3] + mgL * d1 * q[1]) / KT
            ddz = (M * q[4] + mgL * (d1 * q[2] + d2 * q[1] ** 2)) / KT
            U.append(p['J'][:, None] * (q[2] + ddz) + p['B'][:, None] * (q[1] + dz)
                     + p['K'][:, None] * z)
            if jacobian:
                dq = [-p['a0'] * self.basis[k] for k in range(5)]           # (G, N)
                c = lambda v: v[:, None]                                    # noqa: E731
                d3 = -d1
                dz_c = (M * dq[2] + mgL * c(d1) * dq[0]) / KT
                ddz_c = (M * dq[3] + mgL * (c(d1) * dq[1] + c(d2 * q[1]) * dq[0])) / KT
                dddz_c = (M * dq[4] + mgL * (c(d1) * dq[2] + c(d2 * q[2]) * dq[0]
                                             + c(2 * d2 * q[1]) * dq[1]
                                             + c(d3 * q[1] ** 2) * dq[0])) / KT
                G.append(np.stack([p['J'][i] * (dq[2] + dddz_c) + p['B'][i] * (dq[1] + ddz_c)
                                   + p['K'][i] * dz_c for i in range(2)]))
        return np.array(U), (np.array(G) if jacobian else None)


def _excess(prob: Problem, U, limit: float, late_limit: float) -> float:
    late = prob.t >= LATE_S
    peak = np.abs(U).max(axis=(1, 2))
    late_peak = np.abs(U[:, :, late]).max(axis=(1, 2))
    return float(np.sum(np.maximum(0.0, peak - limit))
                 + LATE_WEIGHT * np.sum(np.maximum(0.0, late_peak - late_limit)))


def design(prob: Problem, knots: int, limit: float, late_limit: float, tail: float,
           iterations: int = 15, log=print) -> np.ndarray:
    """The sequential LP of the module docstring; returns the snap values."""
    from scipy.optimize import linprog
    n = knots
    end, end_rhs = end_conditions(n)
    snap = np.linalg.lstsq(end, end_rhs, rcond=None)[0]
    a0s = [p['a0'] for p in prob.plants]
    extremes = [(a0, prob.plants[int(np.argmin(np.abs(np.array(a0s) - a0)))]['j0'])
                for a0 in (min(a0s), max(a0s))]        # j0: their plants'
    tail_idx = prob.t >= 1.0 - 1e-12

    def off_tail(plan) -> bool:
        """Whether the plan misses |e_s| <= tail on [1 s, T] (the start may; a step's LP
        solution holds it, since e_s is linear in the snap values)."""
        return any(np.abs(prob.e_s(plan, a0, j0)[0][tail_idx]).max() > tail + 1e-6
                   for a0, j0 in extremes)

    late = np.tile(prob.t >= LATE_S, 2)
    P = len(prob.plants)
    delta = 50.0
    for it in range(iterations):
        U, Gj = prob.torques(snap, jacobian=True)
        Uf, Gf = U.reshape(P, -1), Gj.reshape(P, -1, n)
        rows, rhs = [], []
        for p in range(P):
            for sel, lim, col in ((np.abs(Uf[p]) > limit - 25.0, limit, p),
                                  (late & (np.abs(Uf[p]) > late_limit - 20.0), late_limit, P + p)):
                if np.any(sel):
                    S = np.zeros((int(sel.sum()), 2 * P))
                    S[:, col] = -1.0
                    rows += [np.hstack([Gf[p][sel], S]), np.hstack([-Gf[p][sel], S])]
                    rhs += [lim - Uf[p][sel], lim + Uf[p][sel]]
        for a0, j0 in extremes:                   # |e_s| <= tail on [1 s, T]
            pos = prob.e_s(snap, a0, j0)[0][tail_idx]
            Gt = np.hstack([a0 * prob.basis[0][tail_idx], np.zeros((int(tail_idx.sum()), 2 * P))])
            rows += [Gt, -Gt]
            rhs += [tail - pos, tail + pos]
        A = np.vstack(rows)
        b = np.concatenate(rhs)
        Aeq = np.hstack([end, np.zeros((end.shape[0], 2 * P))])
        r = linprog(np.concatenate([np.zeros(n), np.ones(P), LATE_WEIGHT * np.ones(P)]),
                    A_ub=A, b_ub=b, A_eq=Aeq, b_eq=end_rhs - end @ snap,
                    bounds=[(-delta, delta)] * n + [(0.0, None)] * (2 * P), method='highs')
        if r.status != 0:
            log(f'  LP {it}: {r.message}')
            break
        trial = snap + r.x[:n]
        before = _excess(prob, U, limit, late_limit)
        after = _excess(prob, prob.torques(trial)[0], limit, late_limit)
        if (off_tail(trial), after) < (off_tail(snap), before):   # the tail first, then the
            snap, delta = trial, delta * 1.5                          # excess
        else:
            delta *= 0.3
        log(f'  step {it:2d}: excess {min(before, after):9.2f} N m (trust region {delta:.3g})')
        if delta < 1e-3:
            break
    return snap


def params_line(name: str, values) -> str:
    """A params file's line ``name: [v, ...]`` of the designed values (6 significant digits)."""
    return f'{name}: [' + ', '.join(f'{v:.6g}' for v in values) + ']'


def summary(prob: Problem, snap, limit: float, late_limit: float) -> str:
    U, _ = prob.torques(snap)
    peak = np.abs(U).max(axis=(1, 2))
    late = np.abs(U[:, :, prob.t >= LATE_S]).max(axis=(1, 2))
    return (f'{len(peak)} design plants: peak torque <= {limit:g} N m on '
            f'{int(np.sum(peak <= limit))}, <= 50 N m on {int(np.sum(peak <= 50.0))}; '
            f'after {LATE_S:g} s <= {late_limit:g} N m on {int(np.sum(late <= late_limit))}')


def compare(pp: dict, cp: dict, knots: int, psi_s: float) -> None:
    """Peak rotor torque along the config's snap plan and along the psi plan of ``psi_s``, on
    the nominal plant, check_issue3's 20 plants of seed 3 and the box's corners."""
    from rlfj_sim.check_issue3 import acceptance_plants
    from rlfj_control.core.startup import SnapPlan
    plants = [pp] + [p for _, p, _ in acceptance_plants(pp, Box.from_params(cp))]
    prob = Problem(pp, cp, plants, len(cp['startup_snap']))
    snap = SnapPlan(cp['startup_snap']).snap
    psi_prob = Problem(pp, dict(cp, startup_s=psi_s), plants, len(snap))  # its j0 part, grid
    psi = times_psi(2, psi_prob.t, psi_s)
    bins = (0.0, 45.0, 50.0, 55.0, math.inf)
    for label, U in ((f"snap plan, startup_s {cp['startup_s']:g} s", prob.torques(snap)[0]),
                     (f'psi plan, startup_s {psi_s:g} s',
                      psi_prob.torques(snap, a0_part=psi)[0])):
        peak = np.abs(U).max(axis=(1, 2))
        counts = ', '.join(f'{int(np.sum((peak >= lo) & (peak < hi)))} in [{lo:g}, {hi:g})'
                           for lo, hi in zip(bins, bins[1:]))
        print(f'{label}: peak rotor torque [N m] of {len(peak)} plants: {counts}')


def own_plan(cp: dict, plant: dict, knots: int = KNOTS, limit: float = LIMIT_NM,
             late_limit: float = LATE_LIMIT_NM, tail: float = TAIL_RAD) -> tuple[list, float]:
    """The plan the LP makes for ``plant`` alone (its parameters, the start-up and q_d of
    ``cp``): (its snap values, the peak rotor torque along it on that plant [N m]). What a
    start-up that knew the plant could follow."""
    prob = Problem(plant, cp, [plant], knots)
    snap = design(prob, knots, limit, late_limit, tail, log=lambda *a: None)
    return [float(v) for v in snap], float(np.abs(prob.torques(snap)[0]).max())


def _own_plan_run(job) -> tuple:
    """One plant of :func:`oracle`: its own plan, then both scenarios under it."""
    from rlfj_sim.check_issue3 import pair
    name, cp, plant, knots, limit, late_limit, tail = job
    snap, peak = own_plan(cp, plant, knots, limit, late_limit, tail)
    both, fail = pair(dict(plant), dict(cp, startup_snap=snap, identify_link_length=False))
    return name, peak, both, fail


def failing_plants(pp: dict, cp: dict) -> list[tuple[str, dict]]:
    """(name, plant) of check_issue3's plants (seed 3 and the corners) on which the config
    misses a robustness figure (the batch simulator, 2 processes)."""
    from rlfj_sim.check_issue3 import acceptance_plants, batch_pairs, meets_figures
    plants = acceptance_plants(pp, Box.from_params(cp))
    failing = {r[0] for r in batch_pairs(pp, cp, plants, 2) if not meets_figures(r[1], r[2])}
    return [(name, p) for name, p, _ in plants if name in failing]


def oracle(pp: dict, cp: dict, args) -> None:
    """Would a start-up made for the plant rescue the plants the config fails? Each failing
    plant of check_issue3's set gets the plan the LP makes for it alone (the limits and tail of
    the command line); then both scenarios run under that plan, the controller keeping its
    nominal model, not measuring the length (``check_issue3 --true-model`` gives it the plant
    as its model as well)."""
    from rlfj_sim.check_issue3 import meets_figures
    from rlfj_sim.pool import ordered_map
    t0 = time.perf_counter()
    jobs = [(name, cp, p, args.knots, args.limit_Nm, args.late_limit_Nm, args.tail_rad)
            for name, p in failing_plants(pp, cp)]
    rows = list(ordered_map(_own_plan_run, jobs, 2))
    for name, peak, both, fail in rows:
        print(f'  {name:16s} own plan peak {peak:6.1f} N m: '
              f"{'meets' if meets_figures(both, fail) else 'fails'} the figures (both "
              f"{both['max_e_1_10']:.3g}, fail {fail['max_e_4_10']:.3g} rad)")
    within = [r for r in rows if r[1] <= 50.0]
    print(f'{len(rows)} plants fail with the shared plan; their own plan stays within 50 N m on '
          f'{len(within)}; with it {sum(meets_figures(r[2], r[3]) for r in rows)} meet every '
          f'figure ({sum(meets_figures(r[2], r[3]) for r in within)} of those within 50 N m) '
          f'({time.perf_counter() - t0:.0f} s)')


def known_plan(pp: dict, cp: dict, known: dict, count: int, seed: int, knots: int,
               limit: float, late_limit: float, tail: float) -> list:
    """The plan the LP makes over the box's plants with the parameters of ``known`` (name ->
    values) known (the box over the rest of ``uncertain_parameters``): what a controller that
    had measured those parameters could follow."""
    rest = [k for k in cp['uncertain_parameters'] if k not in known]
    ppK, cpK = dict(pp, **known), dict(cp, **known, uncertain_parameters=rest)
    prob = Problem(ppK, cpK, design_plants(ppK, Box.from_params(cpK), count, seed), knots)
    return [float(v) for v in design(prob, knots, limit, late_limit, tail, log=lambda *a: None)]


def length_plan(pp: dict, cp: dict, length: float, *design_args, **design_kwargs) -> list:
    """The plan over the box's plants of one link length [m] (:func:`known_plan`: ``count``,
    ``seed``, ``knots``, ``limit``, ``late_limit``, ``tail``)."""
    return known_plan(pp, cp, {'link_length_m': [length]}, *design_args, **design_kwargs)


def _known_run(job) -> tuple:
    """One plant of :func:`with_known`: both scenarios with the controller's model holding
    the plant's ``known`` values and the plan ``snap`` made with them known."""
    from rlfj_sim.check_issue3 import pair
    name, cp, plant, known, snap = job
    return (name, *pair(dict(plant), dict(cp, **known, identify_link_length=False,
                                          startup_snap=snap)))


def with_known(pp: dict, cp: dict, args) -> None:
    """Would measuring the parameters of ``--known`` before the start-up's plan serve the
    plants the config fails? Each failing plant of check_issue3's set runs with those
    parameters known: the controller's model holds the plant's values of them, and its plan
    is the one the LP makes over the box with them known (:func:`known_plan`, one per set of
    values: the corners share them; as the plans by length do for the length alone)."""
    from rlfj_sim.check_issue3 import UNCERTAIN, meets_figures
    from rlfj_sim.pool import ordered_map
    if not set(args.known) <= set(UNCERTAIN):
        raise SystemExit(f'startup_plan: --known takes names of {list(UNCERTAIN)}, '
                         f'got {args.known}')
    t0 = time.perf_counter()
    failing = failing_plants(pp, cp)
    knowns = [{k: plant[k] for k in args.known} for _, plant in failing]
    values = {repr(known): known for known in knowns}           # each set of values once
    snaps = dict(zip(values, ordered_map(
        partial(known_plan, pp, cp, count=args.plants, seed=args.seed, knots=args.knots,
                limit=args.limit_Nm, late_limit=args.late_limit_Nm, tail=args.tail_rad),
        list(values.values()), 2)))
    rows = list(ordered_map(_known_run, [(name, cp, plant, known, snaps[repr(known)])
                                         for (name, plant), known in zip(failing, knowns)], 2))
    for name, both, fail in rows:
        print(f"  {name:16s} {'meets' if meets_figures(both, fail) else 'fails'} the figures "
              f"(both {both['max_e_1_10']:.3g}, fail {fail['max_e_4_10']:.3g} rad, last at "
              f"the limit {max(both['last_at_limit_s'], fail['last_at_limit_s']):.3g} s)")
    served = [r[0] for r in rows if meets_figures(r[1], r[2])]
    print(f"{len(rows)} plants fail with the config; with {', '.join(args.known)} known "
          f"({len(values)} plans) {len(served)} meet every figure "
          f"({', '.join(served) or 'none'}) ({time.perf_counter() - t0:.0f} s)")


def by_length(pp: dict, cp: dict, args) -> None:
    """The plans by length of ``identify_link_length`` (core/length_id.py): one plan for each
    length of ``--by-length`` (over the box at that length), printed as the params file's
    length_plan_* lines; then check_issue3's plants whose length that table covers (with the
    config's plan at the nominal length) run with the length measured and the table, against
    the config without the measurement."""
    from rlfj_sim.check_issue3 import acceptance_plants, batch_pairs, meets_figures
    from rlfj_sim.pool import ordered_map
    box = Box.from_params(cp)
    nominal = pp['link_length_m'][0]
    lengths = sorted(args.by_length)
    lo, hi = nominal * (1.0 - box.length), nominal * (1.0 + box.length)
    if (pp['model'] != 'single_link' or len(pp['joints']) != 1 or nominal in lengths
            or lengths[0] < lo - 1e-12 or lengths[-1] > hi + 1e-12):
        raise SystemExit(f'startup_plan: --by-length needs a single link and lengths within '
                         f'[{lo:g}, {hi:g}] m, the box, other than the nominal {nominal:g} m; '
                         f'got {lengths}')
    t0 = time.perf_counter()
    designed = list(ordered_map(partial(length_plan, pp, cp, count=args.plants, seed=args.seed,
                                        knots=args.knots, limit=args.limit_Nm,
                                        late_limit=args.late_limit_Nm, tail=args.tail_rad),
                                lengths, 2))
    print(f'plans for link lengths {lengths} m designed ({time.perf_counter() - t0:.0f} s)')
    snaps = [v for row in designed for v in row]
    print(params_line('length_plan_lengths_m', lengths))
    print(params_line('length_plan_snaps', snaps))
    table = dict(cp, identify_link_length=True, length_plan_lengths_m=lengths,
                 length_plan_snaps=snaps)
    short, long = min(nominal, lengths[0]), max(nominal, lengths[-1])
    plants = [r for r in acceptance_plants(pp, box)
              if short <= r[1]['link_length_m'][0] <= long]
    before, after = ({r[0] for r in batch_pairs(pp, c, plants, 2) if meets_figures(r[1], r[2])}
                     for c in (dict(cp, identify_link_length=False), table))
    print(f'{len(plants)} plants of {short:g} to {long:g} m: {len(before)} meet every figure '
          f'with the config, {len(after)} with the length measured and these plans; gained '
          f"{sorted(after - before) or 'none'}, lost {sorted(before - after) or 'none'} "
          f'({time.perf_counter() - t0:.0f} s)')


def main(argv=None) -> int:
    from rlfj_sim.check_issue3 import ROBUST_CONFIG, load
    ap = argparse.ArgumentParser(prog='startup_plan', description=__doc__.splitlines()[0])
    ap.add_argument('--config', type=Path, default=ROBUST_CONFIG)
    ap.add_argument('--knots', type=int, default=KNOTS)
    ap.add_argument('--limit-Nm', type=float, default=LIMIT_NM)
    ap.add_argument('--late-limit-Nm', type=float, default=LATE_LIMIT_NM)
    ap.add_argument('--tail-rad', type=float, default=TAIL_RAD)
    ap.add_argument('--plants', type=int, default=100)
    ap.add_argument('--seed', type=int, default=101)
    ap.add_argument('--compare', action='store_true',
                    help="no design: peak torques along the config's plan and along psi at "
                         "--psi-s on check_issue3's plants (seed 3 and the corners)")
    ap.add_argument('--psi-s', type=float, default=1.0)
    ap.add_argument('--oracle', action='store_true',
                    help="no design: each plant of check_issue3's set that the config fails "
                         'gets the plan made for it alone, then runs under it (about 2.5 min)')
    ap.add_argument('--by-length', type=lambda v: [float(x) for x in v.split(',')],
                    metavar='L1,L2,...',
                    help='no design of the shared plan: the plans by length of '
                         'identify_link_length for these link lengths [m] (the length_plan_* '
                         "lines), then check_issue3's plants they cover with the length measured "
                         'against the config without (about 8.5 min for 1.25,1.5)')
    ap.add_argument('--known', type=lambda v: v.split(','), metavar='NAME,NAME,...',
                    help="no design of the shared plan: each plant of check_issue3's set that "
                         'the config fails runs with these parameters known (the model holds '
                         "the plant's values, the plan is made over the box with them known; "
                         'one plan per set of their values)')
    args = ap.parse_args(argv)
    pp, cp = load(args.config)
    if args.known:
        with_known(pp, cp, args)
        return 0
    if args.by_length:
        by_length(pp, cp, args)
        return 0
    if args.compare:
        compare(pp, cp, args.knots, args.psi_s)
        return 0
    if args.oracle:
        oracle(pp, cp, args)
        return 0
    t0 = time.perf_counter()
    prob = Problem(pp, cp, design_plants(pp, Box.from_params(cp), args.plants, args.seed),
                   args.knots)
    start = design(prob, args.knots, args.limit_Nm, args.late_limit_Nm, args.tail_rad,
                   iterations=0)                     # the least-norm plan at rest
    print('start (least-norm plan at rest): '
          f'{summary(prob, start, args.limit_Nm, args.late_limit_Nm)}')
    snap = design(prob, args.knots, args.limit_Nm, args.late_limit_Nm, args.tail_rad)
    print(f'designed: {summary(prob, snap, args.limit_Nm, args.late_limit_Nm)} '
          f'({time.perf_counter() - t0:.0f} s)')
    print(params_line('startup_snap', snap))
    return 0


if __name__ == '__main__':
    sys.exit(main())
