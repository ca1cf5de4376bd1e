"""Theorem 3.1's guarantee checked on a recorded run: envelope, ultimate ball, assumption (3.18).

The bag does not store the controller's parameters (the recorder records topics only), so they
come from the params file the run used (``--params-file``); that it matches the bag is checked
(joints, the law's name, gamma_2 of every sample). The math is in
:mod:`rlfj_control.core.guarantee`; this module takes the arrays out of a :class:`Recording`.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from rlfj_control.core import guarantee as g
from rlfj_control.core.bounds import Box
from rlfj_control.core.law import BaselineLaw, ModelDerivativeLaw, make_law
from rlfj_control.core.model import model_from_params
from rlfj_control.nodes.wire import CONTROLLER_STATE

from .figures import jsonable, save_figure
from .recording import AnalysisError, Params, Recording

TOLERANCE = 1e-9   # relative slack of "inside the envelope" (rounding of the recorded values)
ASSUMPTIONS = ('rho_L', 'rho_eta_1', 'rho_eta_2', 'rho_pi_1', 'rho_pi_2')


@dataclass
class GuaranteeReport:
    """The figures `analyze` prints for the guarantee; fractions are of the recorded samples."""

    law: str                      # class and derivative mode used by the run
    what_rho_bound: str           # the w's of (3.18) the robust terms must dominate
    lambda_1: float
    gamma_2: float
    lambda_3: float
    eps: float                    # (3.22)
    eps_bar: float                # max over the run of epsilon with the slope-cap terms
    B_0: float                    # (3.35) with eps_bar
    B_0_eps: float                # (3.35) with (3.22) alone
    e_L_ultimate_rad: float       # n sqrt(a) / alpha, the limit of (3.39)
    x0: float
    x_final: float
    x_inside_A4: float            # fraction of samples with ||x|| <= (A.4)
    x_inside_336: float           # ... <= (3.36)
    x_first_exit_s: float         # first time ||x|| > (A.4) (nan: never)
    x_max_ratio_A4: float         # max ||x|| / (A.4)
    e_L_checked_from_s: float
    e_L_inside_339: float
    e_L_first_exit_s: float
    e_L_max_ratio_339: float
    # name -> {'all', 'before_fault', 'after_fault'}
    assumption: dict = field(default_factory=dict)
    plant_in_box: str = ''
    notes: list = field(default_factory=list)
    series: dict = field(default_factory=dict)       # t, ||x||, envelopes, ||e_L||, its bound

    def table(self) -> str:
        """The report as lines for a terminal."""
        lines = [f'  law                              {self.law}',
                 f'  (3.18) bounds                    {self.what_rho_bound}',
                 f'  lambda_1 (3.19)                  {self.lambda_1:.6g}',
                 f'  gamma_2 (3.16)                   {self.gamma_2:.6g}',
                 f'  lambda_3 (3.21)                  {self.lambda_3:.6g} 1/s',
                 f'  epsilon (3.22)                   {self.eps:.6g}',
                 f'  epsilon with slope caps, max     {self.eps_bar:.6g}',
                 f'  B_0 (3.35), with that epsilon    {self.B_0:.6g}',
                 f'  B_0 (3.35), epsilon (3.22) only  {self.B_0_eps:.6g}',
                 f'  ||e_L|| ultimate bound (3.39)    {self.e_L_ultimate_rad:.6g} rad',
                 f'  ||x(0)||, ||x(end)||             {self.x0:.6g}, {self.x_final:.6g}',
                 f'  ||x|| inside (A.4)               {100 * self.x_inside_A4:.2f} % of samples'
                 f', first exit {_time(self.x_first_exit_s)}, max ratio '
                 f'{self.x_max_ratio_A4:.3g}',
                 f'  ||x|| inside (3.36)              {100 * self.x_inside_336:.2f} %',
                 f'  ||e_L|| inside (3.39) from {self.e_L_checked_from_s:g} s  '
                 f'{100 * self.e_L_inside_339:.2f} %, first exit {_time(self.e_L_first_exit_s)}'
                 f', max ratio {self.e_L_max_ratio_339:.3g}']
        if self.assumption:
            lines.append(f'  true plant in the uncertainty box {self.plant_in_box}')
            lines.append('  (3.18) held on                   all / before fault / after fault')
            for name, fr in self.assumption.items():
                lines.append(f'    {name:30s} ' + ' / '.join(
                    'n/a' if math.isnan(fr[k]) else f'{100 * fr[k]:.1f} %'
                    for k in ('all', 'before_fault', 'after_fault')))
        lines += [f'  note: {n}' for n in self.notes]
        return '\n'.join(lines)


def _time(t: float) -> str:
    return 'never' if math.isnan(t) else f'at t = {t:.4g} s'


def _fraction(mask: np.ndarray) -> float:
    return float(np.mean(mask)) if mask.size else math.nan


def _max_ratio(value: np.ndarray, bound: np.ndarray) -> float:
    """max value / bound over the samples with a positive bound (nan if there are none)."""
    pos = bound > 0
    return float(np.max(value[pos] / bound[pos])) if pos.any() else math.nan


def _first_exit(t: np.ndarray, inside: np.ndarray) -> float:
    out = np.flatnonzero(~inside)
    return float(t[out[0]]) if out.size else math.nan


def _plant_in_box(true, nominal, box: Box) -> str:
    """'yes', or 'no: ...' naming each parameter of the true plant outside the controller's box
    nominal * [1 - u_k, 1 + u_k] (u_k = 0 for a parameter it takes as known)."""
    bad = []
    pairs = [('link_mass_kg', true.links.mass, nominal.links.mass),
             ('link_length_m', true.links.length, nominal.links.length)]
    for i, (a, b) in enumerate(((true.act1, nominal.act1), (true.act2, nominal.act2)), 1):
        pairs += [(f'J{i}_kgm2', a.J, b.J), (f'B{i}_Nms_per_rad', a.B, b.B),
                  (f'K{i}_Nm_per_rad', a.K, b.K)]
        if not np.allclose(a.gamma, b.gamma):
            bad.append(f'gear ratio {i} differs (taken as known)')
    for name, x, x0 in pairs:
        u = box.rel(name)
        if np.any(x < x0 * (1 - u) * (1 - 1e-12)) or np.any(x > x0 * (1 + u) * (1 + 1e-12)):
            bad.append(name)
    if true.links.gravity != nominal.links.gravity:
        bad.append('gravity differs (taken as known)')
    return 'yes' if not bad else 'no: ' + ', '.join(bad)


def _aligned(rec: Recording):
    """Indices into /controller_state, /joint_states (= /motor_states) of the common stamps."""
    cs, js, ms = rec.data.controller_state, rec.data.joint_states, rec.data.motor_states
    if not np.array_equal(js.stamp, ms.stamp):
        raise AnalysisError(f'bag {rec.path}: /joint_states and /motor_states stamps differ; '
                            'the (3.18) check needs both of each sample')
    common, i_cs, i_js = np.intersect1d(cs.stamp, js.stamp, return_indices=True)
    if common.size < 3:
        raise AnalysisError(f'bag {rec.path}: fewer than 3 controller states match a joint '
                            'state by stamp')
    return i_cs, i_js


def _recorded(rec: Recording) -> g.Recorded:
    """The samples of (3.18) from the bag: states, law outputs, the torque applied after them."""
    cs, js, ms = rec.data.controller_state, rec.data.joint_states, rec.data.motor_states
    i_cs, i_js = _aligned(rec)
    n = len(rec.joints)
    nxt = np.minimum(i_js + 1, len(ms.stamp) - 1)   # effort at k+1: applied over [t_k, t_k+1]
    keep = i_js + 1 < len(ms.stamp)
    i_cs, i_js, nxt = i_cs[keep], i_js[keep], nxt[keep]
    m_idx = [ms.names.index(m) for m in rec.motors]
    blocks = lambda a, idx: np.stack((a[idx][:, m_idx[:n]], a[idx][:, m_idx[n:]]))  # noqa
    pair = lambda a, b: np.stack((a[i_cs], b[i_cs]))   # noqa: E731
    return g.Recorded(
        t=cs.stamp[i_cs], q=js.position[i_js], dq=js.velocity[i_js],
        q_m=blocks(ms.position, i_js), dq_m=blocks(ms.velocity, i_js),
        r_L=cs.r_L[i_cs], u_L=cs.u_L[i_cs], eta=pair(cs.eta_1, cs.eta_2),
        u_eta=pair(cs.u_eta_1, cs.u_eta_2), Pi=pair(cs.Pi_1, cs.Pi_2),
        u_m=pair(cs.u_m1, cs.u_m2), tau=blocks(ms.effort, nxt),
        rho_L=cs.rho_L[i_cs], rho_eta=pair(cs.rho_eta_1, cs.rho_eta_2),
        rho_pi=pair(cs.rho_pi_1, cs.rho_pi_2), gamma_2=cs.gamma_2[i_cs])


def _law_name(law, cp) -> tuple[str, str]:
    if isinstance(law, ModelDerivativeLaw):
        return (f"ModelDerivativeLaw (law '{cp['law']}', derivative_mode "
                f"'{cp['derivative_mode']}')",
                'the residuals after nominal feedforward (w - w_hat, tau in place of u_m)')
    return (f"RobustLaw (law '{cp['law']}', derivative_mode '{cp['derivative_mode']}', "
            "the paper's Section V law)",
            "the paper's w_L, w_eta_i, w_pi_i (3.4), (3.10), (3.14) (tau in place of u_m)")


def check_guarantee(rec: Recording, params: Params) -> GuaranteeReport:
    """Envelope (A.4), (3.36), (3.39), ball (3.35) and, with a plant section, (3.18)."""
    cp = params.controller
    cs = rec.data.controller_state
    if not rec.data.counts.get(CONTROLLER_STATE):
        raise AnalysisError(f'bag {rec.path} has no topic {CONTROLLER_STATE}: the guarantee '
                            'check needs the recorded ||x||, rho_L, rho_eta_i, rho_pi_i')
    law = make_law(cp)
    if isinstance(law, BaselineLaw):
        raise AnalysisError(f"params file {params.path}: law 'pd_gravity' has no guarantee "
                            '(Theorem 3.1 is about the robust law)')
    if cs.law and cs.law != cp['law']:
        raise AnalysisError(f"params file {params.path} does not match bag {rec.path}: law "
                            f"'{cp['law']}', the bag's controller ran '{cs.law}'")
    b = law.bounds
    if not np.allclose(cs.gamma_2, b.gamma_2, rtol=1e-12, atol=0.0):
        raise AnalysisError(
            f'params file {params.path} does not match bag {rec.path}: gamma_2 (3.16) = '
            f'{b.gamma_2:.6g} from its bounds, the bag recorded {cs.gamma_2[0]:.6g}')
    residual = isinstance(law, ModelDerivativeLaw)
    caps = law.slope_max if residual else (0.0, 0.0, 0.0)
    c = g.constants(b, law.gains, len(rec.joints), caps)
    name, bound_text = _law_name(law, cp)
    notes = []

    t = cs.stamp - cs.stamp[0]
    x = cs.x_norm
    eps_t = g.eps_effective(c, cs.rho_L, np.stack((cs.rho_eta_1, cs.rho_eta_2)),
                            np.stack((cs.rho_pi_1, cs.rho_pi_2)))
    eps_bar = float(np.max(eps_t))
    if eps_bar > c.eps:
        notes.append(f'the slope caps {caps} make Lemma B.1 hold with eps_j + rho_j^2/s_j: '
                     f'epsilon up to {eps_bar:.4g} along the run, used for the envelope')
    env = g.envelope_x(c, t, x[0], eps_bar)
    env336 = g.envelope_x_336(c, t, x[0], eps_bar)
    inside = x <= env * (1 + TOLERANCE)
    e_norm = np.linalg.norm(cs.e_L, axis=1)
    startup = float(cp['startup_s']) if residual else 0.0
    if startup > 0.0:
        e0 = 0.0     # the start-up reference matches e_L(0): e_L' = q_d' - q starts at 0
        notes.append(f'(3.39) is checked from t = {startup:g} s: before, the law tracks its '
                     'start-up reference q_d\' (its e_L\'(0) = 0), not the recorded e_L = q_d - q')
    else:
        e0 = float(e_norm[0])
    e_env = g.envelope_e(c, t, e0, x[0], eps_bar)
    sel = t >= startup
    e_in = e_norm[sel] <= e_env[sel] * (1 + TOLERANCE)
    notes.append('Theorem 3.1 is a continuous-time result for the unsaturated, fault-free '
                 'plant; the run is sampled (ZOH) and may saturate or lose an actuator')
    report = GuaranteeReport(
        law=name, what_rho_bound=bound_text, lambda_1=c.lambda_1, gamma_2=c.gamma_2,
        lambda_3=c.lambda_3, eps=c.eps, eps_bar=eps_bar, B_0=g.ultimate_ball(c, eps_bar),
        B_0_eps=g.ultimate_ball(c, c.eps), e_L_ultimate_rad=g.e_L_ultimate(c, eps_bar),
        x0=float(x[0]), x_final=float(x[-1]), x_inside_A4=_fraction(inside),
        x_inside_336=_fraction(x <= env336 * (1 + TOLERANCE)),
        x_first_exit_s=_first_exit(t, inside), x_max_ratio_A4=_max_ratio(x, env),
        e_L_checked_from_s=startup, e_L_inside_339=_fraction(e_in),
        e_L_first_exit_s=_first_exit(t[sel], e_in),
        e_L_max_ratio_339=_max_ratio(e_norm[sel], e_env[sel]),
        notes=notes,
        series={'t_s': t, 'x_norm': x, 'envelope_A4': env, 'envelope_3_36': env336,
                'e_L_norm_rad': e_norm, 'envelope_3_39_rad': e_env})
    if params.plant is None:
        report.notes.append('no plant section in the params file (a robot?): the true plant '
                            'is unknown, (3.18) not checked')
        return report
    if residual and (law.windup_limit > 0 or law.windup_rate_limit > 0):
        report.notes.append('windup limits are set: the soft-limited virtual controls have no '
                            'feedback/feedforward split, (3.18) not checked')
        return report
    report.assumption, report.plant_in_box = _assumption(rec, params, law)
    return report


def _assumption(rec: Recording, params: Params, law):
    """Fractions of samples where each inequality of (3.18) held, and the box check."""
    from rlfj_sim.plant import Disturbances

    pp, cp = params.plant, params.controller
    true = model_from_params(pp)
    r = _recorded(rec)
    dist = Disturbances(pp['T_L_amplitude_Nm'], pp['T_L_frequency_rad_s'],
                        pp['T_m_amplitude_Nm'], pp['T_m_frequency_rad_s'])
    d = np.array([dist(tk, len(rec.joints)) for tk in r.t])        # (N, 3, n): T_L, T_m1, T_m2
    T_L, T_m = d[:, 0], np.moveaxis(d[:, 1:], 1, 0)
    held = g.assumption_holds(true, r, T_L, T_m, law)
    tf = math.inf if rec.fault_time is None else rec.fault_time
    before, after = r.t < tf, r.t >= tf
    out = {}
    for key in ASSUMPTIONS:
        h = held[key]
        label = {'rho_L': 'rho_L >= ||w_L||'}.get(
            key, f"{key} >= ||w_{key[4:]}||")
        out[label] = {'all': _fraction(h), 'before_fault': _fraction(h[before]),
                      'after_fault': _fraction(h[after])}
    return out, _plant_in_box(true, model_from_params(cp), Box.from_params(cp))


def write_guarantee(report: GuaranteeReport, png: str | Path, title: str = '') -> tuple[Path, Path]:
    """Plot ||x|| against (A.4) and (3.36), ||e_L|| against (3.39); write PNG and JSON."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    png = Path(png)
    s = report.series
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8.0, 6.0))
    ax1.semilogy(s['t_s'], s['x_norm'], lw=0.9, label='recorded ||x||')
    ax1.semilogy(s['t_s'], s['envelope_A4'], lw=0.9, ls='--', label='envelope (A.4)')
    ax1.semilogy(s['t_s'], s['envelope_3_36'], lw=0.9, ls=':', label='envelope (3.36)')
    ax1.axhline(report.B_0, color='k', lw=0.6, ls='-.', label=f'B_0 (3.35) = {report.B_0:.3g}')
    ax1.set_ylabel('||x||')
    ax1.legend(fontsize=7)
    ax2.semilogy(s['t_s'], s['e_L_norm_rad'], lw=0.9, label='recorded ||e_L||')
    ax2.semilogy(s['t_s'], s['envelope_3_39_rad'], lw=0.9, ls='--', label='bound (3.39)')
    ax2.set_ylabel('||e_L|| [rad]')
    ax2.set_xlabel('time from the first sample [s]')
    ax2.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.grid(True, lw=0.3)
    save_figure(fig, png, title)
    js = png.with_suffix('.json')
    js.write_text(json.dumps(jsonable(asdict(report))))
    return png, js
