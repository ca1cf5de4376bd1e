"""Sampled-data check of the robust law: can its gains and epsilons be realised at the rate?

Each level of the cascade (3.15) is, near its own error y = 0, a linear loop whose gain is the
boundary-layer slope of its robust term plus the linear gain:

* link level: u_L changes by S_L = (k_L gamma_2 + 2 s_L) / k_bar_TL per rad/s of r_L, with
  s_L = rho_L^2 / eps_L the slope of v_L / 2 (3.17); the link torque 1/2 K_bar_T S_L r_L acts
  on M, so the r_L loop runs at lambda_L = 1/2 S_L lambda_max(M^-1 K_bar_T) [1/s]: for an arm
  the fastest direction is the lightest eigen-direction of M (the 2-link arm's is 25 x lighter
  than its heaviest), taken over the desired trajectory;
* eta level: eta_i_dot = -(k_eta_i gamma_2 + s_eta_i) eta_i + ..., s_eta_i = rho_eta_i^2 /
  eps_eta_i, so lambda_eta_i = k_eta_i gamma_2 + s_eta_i [1/s] (independent of the plant);
* Pi level: J_i Pi_i_dot = -(k_pi_i gamma_2 + s_pi_i) Pi_i + ..., lambda_pi_i =
  (k_pi_i gamma_2 + s_pi_i) / J_i.

Held for one sample period dt (ZOH), such a loop is a discrete pole near 1 - lambda dt: it
oscillates for lambda dt > 1 and diverges for lambda dt > 2 (forward-Euler bound; the coupled
cascade is less tolerant). With computed derivatives (derivative_mode 'model', 'corrected'),
u_eta_dot in u_mi contains 1/2 u_L_ddot and k_eta gamma_2 eta_dot, which depend on the rotor
velocity through dz_i: the rotor velocity then sees the link and eta gains too, and its
one-sample gain is about (lambda_L + lambda_eta_i + lambda_pi_i) dt (measured on the 2-link
arm: the common mode of the two rotors along M's light direction, a discrete eigenvalue at
1 - (0.8 to 0.9) x that sum); it is checked against 1 (no oscillating mode) at the nominal
model. :func:`sampled_data_warnings` warns where lambda dt exceeds ``LIMIT`` (0.5) at the
nominal model, and where it exceeds 1 at the worst corner of the uncertainty box (small M, J;
large K_bar), and suggests the epsilon (or cap, or rate) that brings lambda dt to ``TARGET``
(0.25). The rho's are the law's own, evaluated along the desired
trajectory with the nominal windup that holds it (zero tracking errors), so the check needs no
simulation. For derivative_mode 'zero' it also flags the time-scale inversion the shortcut
relies on: 1/2 u_L_dot is not in w_eta_i, so the eta loop must be faster than the link loop.
For derivative_mode 'corrected' on single links it checks the incremental link loop of
:mod:`.link_loop` over the box's range of link input gains (:func:`corrected_link_loop`).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from . import bounds as bnd
from . import link_loop
from .law import bounds_from_params, law_model_from_params, make_law

LIMIT = 0.5
TARGET = 0.25


def _ideal_states(p: Mapping, law, samples: int = 64):
    """(t, q, dq, q_m1, dq_m1, q_m2, dq_m2) on the desired trajectory with the nominal windup."""
    model = law_model_from_params(p)
    links, a1, a2 = model.links, model.act1, model.act2
    traj = law.trajectory
    w = np.asarray(p['qd_frequency_rad_s'], float)
    period = 2 * math.pi / float(np.max(w)) if np.max(w) > 0 else 1.0
    t0 = p.get('startup_s', 0.0) + 0.5
    KT = a1.K_bar + a2.K_bar

    def windup(t):
        qd, dqd, ddqd, _ = traj(t)
        tau = links.mv_b(qd[None], dqd[None], dqd[None], ddqd[None])[0]
        return tau / KT

    h = 1e-5
    for t in np.linspace(t0, t0 + period, samples, endpoint=False):
        qd, dqd, _, _ = traj(t)
        z = windup(t)
        dz = (windup(t + h) - windup(t - h)) / (2 * h)
        yield (float(t), qd, dqd, qd / a1.gamma + z, dqd / a1.gamma + dz,
               qd / a2.gamma + z, dqd / a2.gamma + dz)


def level_rates(p: Mapping) -> dict[str, dict[str, float]]:
    """Per level: max rho along the trajectory, robust slope, and lambda at nominal and at the
    worst corner of the box, for the law ``p`` selects ('robust' only)."""
    law = make_law(dict(p, startup_s=0.0, load_split='windup'))   # no start-up: no fit
    nominal = law_model_from_params(p)
    b = bounds_from_params(p)
    g2, kTL = b.gamma_2, b.kbar_TL
    rho_L = 0.0
    rho_e = np.zeros(2)
    rho_p = np.zeros(2)
    for s in _ideal_states(p, law):
        out = law.step(*s)
        rho_L = max(rho_L, float(out.rho_L))
        rho_e = np.maximum(rho_e, out.rho_eta)
        rho_p = np.maximum(rho_p, out.rho_pi)
    cap = list(p.get('robust_slope_max', [0.0, 0.0, 0.0])) \
        if p['derivative_mode'] in ('model', 'corrected') else [0.0, 0.0, 0.0]

    def slope(rho, eps, c):
        s = rho * rho / eps
        return s if c <= 0 else rho * rho / (eps + rho * rho / c)

    KT_hat = nominal.act1.K_bar + nominal.act2.K_bar
    KT_U = float(np.max(b.kbar_U[0] + b.kbar_U[1]))
    # fastest direction of the nominal link loop along the trajectory: lambda_max(M^-1 K_bar_T)
    q_d = np.array([s[1] for s in _ideal_states(p, law)])
    MK = np.linalg.solve(nominal.links.inertia_b(q_d), np.diag(KT_hat)[None])
    KM_hat = float(np.max(np.linalg.eigvals(MK).real))
    s_L = slope(rho_L, p['eps_L'], cap[0])
    S_L = (p['k_L'] * g2 + 2 * s_L) / kTL
    out = {'L': dict(rho=rho_L, slope=s_L, nominal=0.5 * S_L * KM_hat,
                     worst=0.5 * KT_U * S_L / b.m_L)}
    for i in (0, 1):
        s_e = slope(float(rho_e[i]), p['eps_eta'][i], cap[1])
        lam = p['k_eta'][i] * g2 + s_e
        out[f'eta_{i + 1}'] = dict(rho=float(rho_e[i]), slope=s_e, nominal=lam, worst=lam)
        s_p = slope(float(rho_p[i]), p['eps_pi'][i], cap[2])
        J_hat = float(np.min((nominal.act1, nominal.act2)[i].J))
        out[f'pi_{i + 1}'] = dict(rho=float(rho_p[i]), slope=s_p,
                                  nominal=(p['k_pi'][i] * g2 + s_p) / J_hat,
                                  worst=(p['k_pi'][i] * g2 + s_p) / float(np.min(b.j_L[i])))
    out['_'] = dict(gamma_2=g2, kbar_TL=kTL, KT_U=KT_U, KM_hat=KM_hat, m_L=b.m_L)
    return out


def corrected_link_loop(p: Mapping, rates: Mapping, c: Mapping) -> dict[str, float]:
    """The figures of :mod:`.link_loop` for a single-link parameter set in 'corrected' mode:
    S_L, omega, the box's lambda range, the smallest stable lambda with both actuators and after
    a failure (leak omega / 2: conservative), and the largest k_I_L stable down to the box's
    lambda / MARGIN. ``rates`` and ``c`` as :func:`level_rates` returns them (``c`` its '_')."""
    nominal = law_model_from_params(p)
    box = bnd.Box.from_params(p)
    b = bounds_from_params(p)
    S_L = (p['k_L'] * c['gamma_2'] + 2 * rates['L']['slope']) / c['kbar_TL']
    omega = min(rates['eta_1']['nominal'], rates['eta_2']['nominal'])
    M_hat = np.diagonal(nominal.links.inertia(np.zeros(nominal.n)))
    b_hat = float(np.min((nominal.act1.K_bar + nominal.act2.K_bar) / M_hat))
    lo, hi = link_loop.ratio_range(nominal, box, b.kbar_L, b.kbar_U,
                                   1.0 + box.mass * p['model_mass_position'])
    args = (omega, p['alpha_per_s'], S_L)
    return dict(S_L=S_L, omega=omega, lambda_min=lo, lambda_max=hi,
                stable_from=link_loop.smallest_stable_ratio(*args, p['k_I_L'], b_hat),
                stable_from_failed=link_loop.smallest_stable_ratio(*args, p['k_I_L'], b_hat,
                                                                   leak=0.5 * omega),
                k_I_max=link_loop.largest_stable_k_I(lo, *args, b_hat))


def sampled_data_warnings(p: Mapping, rates: Mapping | None = None) -> list[str]:
    """Warnings (with a concrete suggestion each) for a validated controller parameter set.

    Empty when every level's boundary-layer slope is realisable at ``rate_hz``; the baseline
    'pd_gravity' has no robust terms and gets none. ``rates``: :func:`level_rates` of ``p``
    when the caller has them already.
    """
    if p['law'] != 'robust':
        return []
    dt = 1.0 / p['rate_hz']
    rates = dict(level_rates(p) if rates is None else rates)
    c = rates.pop('_')
    g2 = c['gamma_2']
    warnings = []
    for level, r in rates.items():
        for where, lam, scale in (('nominal model', r['nominal'], LIMIT),
                                  ('worst corner of the box', r['worst'], 2 * LIMIT)):
            if lam * dt <= scale:
                continue
            # the lambda at this 'where' must drop to TARGET / dt: the same factor for every term
            factor = (TARGET / dt) / lam
            if level == 'L':
                lin = p['k_L'] * g2
                need = (factor * (lin + 2 * r['slope']) - lin) / 2      # slope of v_L / 2
                name, eps = 'eps_L', p['eps_L']
            else:
                i = int(level[-1]) - 1
                k = p['k_eta'][i] if level.startswith('eta') else p['k_pi'][i]
                lin = k * g2
                need = factor * (lin + r['slope']) - lin
                name = ('eps_eta' if level.startswith('eta') else 'eps_pi') + f'[{i}]'
                eps = (p['eps_eta'] if level.startswith('eta') else p['eps_pi'])[i]
            if need > 0 and r['rho'] > 0:
                fix = (f'{name} >= {r["rho"] ** 2 / need:.3g} (from {eps:g}: slope '
                       f'rho^2/eps {r["slope"]:.3g} -> {need:.3g})')
            else:
                gain = level == 'L' and 'k_L' or (level.startswith('eta') and 'k_eta' or 'k_pi')
                fix = (f'lower {gain}: its linear part alone gives lambda dt = '
                       f'{lin / (lin + (2 if level == "L" else 1) * r["slope"]) * lam * dt:.3g}')
            warnings.append(
                f'{level} level, {where}: lambda = {lam:.4g} /s, lambda dt = {lam * dt:.3g} > '
                f'{scale:g} at {p["rate_hz"]:g} Hz (rho = {r["rho"]:.4g}); suggest {fix}, or '
                f'rate_hz >= {lam / TARGET:.4g}')
    if p['derivative_mode'] in ('model', 'corrected'):
        for i in (1, 2):
            lam = sum(rates[lv]['nominal'] for lv in ('L', f'eta_{i}', f'pi_{i}'))
            if lam * dt > 2 * LIMIT:
                warnings.append(
                    f'rotor {i} velocity, nominal model: the computed derivatives feed the link '
                    f'and eta gains through to u_m{i}: lambda_L + lambda_eta_{i} + lambda_pi_{i} = '
                    f'{lam:.4g} /s, lambda dt = {lam * dt:.3g} > {2 * LIMIT:g} at '
                    f'{p["rate_hz"]:g} Hz; suggest a lower link slope S_L (k_L, '
                    f'robust_slope_max[0]) or rate_hz >= {lam / (2 * TARGET):.4g}')
    if p['derivative_mode'] == 'corrected' and p['model'] == 'single_link':
        loop = corrected_link_loop(p, rates, c)
        if loop['lambda_min'] < link_loop.MARGIN * loop['stable_from']:
            fix = (f"k_I_L <= {loop['k_I_max']:.3g} (from {p['k_I_L']:g}), or a lower link "
                   if loop['k_I_max'] > 0
                   else '(no k_I_L >= 0 is enough at this slope) a lower link ')
            warnings.append(
                f"link loop of derivative_mode 'corrected' (linearised, both actuators, "
                f"{link_loop.__name__}): stable for lambda >= {loop['stable_from']:.3g}, and the "
                f"box reaches lambda = {loop['lambda_min']:.3g} (the link input gain K_bar_T / M "
                f"over the model's: heavy link, soft springs); suggest {fix}slope S_L = "
                f"{loop['S_L']:.3g} rad per rad/s (k_L, robust_slope_max[0])")
    if p['derivative_mode'] == 'zero':
        lam_L = rates['L']['nominal']
        for i in (1, 2):
            lam_e = rates[f'eta_{i}']['nominal']
            if lam_e < lam_L:
                warnings.append(
                    f"derivative_mode 'zero' drops 1/2 u_L_dot from w_eta_{i} (3.10): the eta_{i} "
                    f'loop ({lam_e:.4g} /s) must then be faster than the link loop '
                    f"({lam_L:.4g} /s) and is not; use derivative_mode 'model'")
    return warnings


def main(argv=None) -> int:
    """Print the check for a params file: python -m rlfj_control.core.sampled FILE."""
    import argparse
    import sys
    from .config import node_params
    from .params import ParameterError
    ap = argparse.ArgumentParser(prog='python -m rlfj_control.core.sampled',
                                 description='boundary-layer rates of each robust term of the '
                                             "controller against its sample period")
    ap.add_argument('params_file', help='ROS 2 params file (config/*.yaml)')
    args = ap.parse_args(argv)
    try:
        p = node_params(args.params_file, 'controller')
    except ParameterError as exc:
        print(f'sampled: {exc}', file=sys.stderr)
        return 2
    rates = level_rates(p)
    for level, r in rates.items():
        if level != '_':
            print(f"{level:6s} rho {r['rho']:10.4g} slope {r['slope']:10.4g} "
                  f"lambda nominal {r['nominal']:10.4g} /s, worst corner {r['worst']:10.4g} /s")
    if p['derivative_mode'] == 'corrected' and p['model'] == 'single_link':
        loop = corrected_link_loop(p, rates, rates['_'])
        print(f"link loop ('corrected'): S_L {loop['S_L']:.3g} rad per rad/s, omega "
              f"{loop['omega']:.4g} /s; input-gain ratio lambda over the box "
              f"[{loop['lambda_min']:.3g}, {loop['lambda_max']:.3g}]; stable from lambda "
              f"{loop['stable_from']:.3g} (both actuators), {loop['stable_from_failed']:.3g} "
              f"(actuator 2 failed, conservative); k_I_L <= {loop['k_I_max']:.3g} keeps "
              f"lambda / {link_loop.MARGIN:g} stable")
    for w in sampled_data_warnings(p, rates):
        print('warning:', w)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
