"""Every acceptance figure of issue 3, offline, with pass/fail: ``python -m rlfj_sim.check_issue3``.

Sections (each can be chosen with ``--only``):

* ``nominal``: the paper's setting (plant at the nominal values (5.1), controller knowing only
  the +/-50 % bounds, (5.2)-(5.3), +/-50 N m limit) with ``--config`` (config/tuned.yaml), both
  actuators and actuator 2 failing at t = 3 s (the controller is not told).
* ``robust``: ``--robust-config`` (config/robust.yaml, the second config that issue 3 allows:
  it trades nominal accuracy for robustness; tuned.yaml diverges on every plant of the box
  through the torque limit, docs/design.md section 4) on 20 seeded random plants (every
  uncertain parameter independently within +/-50 % of nominal; which are uncertain, and the
  bound, are the config's ``uncertain_parameters`` and ``uncertainty``) plus every corner of
  the box,
  both scenarios, in the batch simulator (rlfj_sim.batch: every run equal to its single
  offline run) over the 2 cores; the worst plant named. Plants that diverge run again
  without any torque limit: the line after the divergence check says how many diverge still
  (the loop is unstable on them) and how many do not (saturation is the cause).
  ``--true-model`` also runs the failing plants with the true plant as the controller's model;
  ``--true-model-at T`` runs every plant with the true plant switched in as the model at T s
  (the run-time parameter change), the most a model measured by then could serve;
  ``--bound`` asks rlfj_sim.startup_bound of each failing plant whether any input within the
  torque limit can bring it within 2e-2 rad of q_d by t = 1 s at all, and one with equal
  windups (3.7), and rlfj_sim.failure_bound of each plant that misses the failure figure
  whether actuator 1 alone can bring it within 5e-2 rad by t = 4 s after the paper's equal
  share (3.7). ``--failing-actuator 1`` fails actuator 1 instead of 2 in the failure runs
  (the mirror case; the law and the box are symmetric in the two actuators).
* ``two_link``: config/two_link.yaml (nominal plant), the paper-setting figures.
* ``baseline``: the robust law against the 'pd_gravity' baseline on the worst random plant.
* ``ros``: ``--config`` and the 2-link config through the ROS closed loop (``bringup``: real
  node processes over DDS, lockstep at 1 kHz, actuator 2 of every joint failed through
  /fail_actuator), the paper-setting figures read back from the bags, and the largest
  difference of the recorded states from the offline run (same figures to rounding). Needs
  the installed executables (``source scripts/env.sh``).

Takes minutes (hundreds of 10 s runs at 1 kHz); not part of the default test suite.
"""
from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from functools import partial
from pathlib import Path
from typing import Mapping

import numpy as np

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.model import model_from_params
from rlfj_control.core.params import UNCERTAIN
from rlfj_sim.batch import draw_scales, first_fall, gain_row, simulate_batch
from rlfj_sim.offline import Trace, paper_failure, simulate

ROOT = Path(__file__).resolve().parents[1]
ROBUST_CONFIG = ROOT / 'config' / 'robust.yaml'   # the second config (section robust)
RANDOM_PLANTS, SEED = 20, 3  # the acceptance's plants drawn in the box, and their seed
# |e_L| [rad] after t = 1 s beyond which a run counts as diverged (the +/-50 N m limit keeps
# a run that lost tracking finite)
DIVERGED = 1.0


# --- figures of one run -------------------------------------------------------------------------
def _win(t, a, b):
    return (t >= a - 1e-9) & (t <= b + 1e-9)


def run_figures(trace: Trace, limit, model) -> dict[str, float]:
    """max |e_L| windows, RMS u_m1 over [4, 10], RMS tau_i over [1, 3], total variation of
    each u_m over [1, 10] per second, the largest |u_m| over [1, 10], last time at the torque
    limit. Torques are the applied ones (the command clipped to the limit, zero while an
    actuator is failed): the command of a failed actuator, which the controller is not told
    about, drives nothing."""
    t = trace.t
    e = np.abs(trace.e_L)
    finite = np.all(np.isfinite(trace.x)) and np.all(np.isfinite(trace.command))
    n = len(trace.joints)
    q = trace.x[:, :n]
    z1 = trace.x[:, 2 * n:3 * n] - q / model.act1.gamma
    z2 = trace.x[:, 4 * n:5 * n] - q / model.act2.gamma
    tau1, tau2 = model.act1.K_bar * z1, model.act2.K_bar * z2            # (4.2)
    cmd = trace.applied      # (N+1, 2, n): torque the actuators produce (0 while failed)
    w = _win(t, 1.0, 10.0)
    tv = [float(np.sum(np.abs(np.diff(cmd[w, i], axis=0)))) / 9.0 for i in (0, 1)]
    lim = np.asarray(limit, float)[:, None]
    at_limit = np.any(np.abs(cmd) >= lim[None] * (1 - 1e-12), axis=(1, 2))
    last_limit = float(t[at_limit][-1]) if np.any(at_limit) else -math.inf
    rms = lambda v, m: float(np.sqrt(np.mean(v[m] ** 2)))  # noqa: E731
    app = trace.applied
    return {
        'finite': finite,
        'max_e_1_10': float(np.max(e[w])) if finite else math.inf,
        'max_e_4_10': float(np.max(e[_win(t, 4.0, 10.0)])) if finite else math.inf,
        'max_e': float(np.max(e)) if finite else math.inf,
        'rms_um1_4_10': rms(app[:, 0], _win(t, 4.0, 10.0)),
        'rms_tau_ratio_1_3': (rms(tau1, _win(t, 1.0, 3.0))
                              / max(rms(tau2, _win(t, 1.0, 3.0)), 1e-300)),
        'tv_um1_per_s': tv[0],
        'tv_um2_per_s': tv[1],
        'max_u_1_10': float(np.max(np.abs(cmd[w]))) if finite else math.inf,
        'last_at_limit_s': last_limit,
    }


def scenario(pp: Mapping, cp: Mapping, fault: bool) -> dict[str, float]:
    faults = paper_failure(pp['joints']) if fault else []
    with np.errstate(all='ignore'):
        trace = simulate(pp, cp, faults)
    return run_figures(trace, pp['torque_limit_Nm'], model_from_params(pp))


def pair(pp: Mapping, cp: Mapping) -> tuple[dict, dict]:
    """(both actuators, actuator 2 failing at 3 s)."""
    return scenario(pp, cp, False), scenario(pp, cp, True)


# --- plants -------------------------------------------------------------------------------------
def random_plants(pp: Mapping, count: int, seed: int, box: Box):
    """``count`` plants drawn uniformly in the box (seeded; the draws of
    :func:`rlfj_sim.batch.draw_scales`), named random#00, random#01, ...; a parameter the box
    takes as known keeps its nominal value."""
    scales = draw_scales(len(pp['joints']), count, seed, box)
    out = []
    for k in range(count):
        p = dict(pp)
        scale = {}
        for name, f in zip(UNCERTAIN, scales[k]):
            p[name] = [v * s for v, s in zip(pp[name], f)]
            scale[name] = [float(s) for s in f]
        out.append((f'random#{k:02d}', p, scale))
    return out


def corner_plants(pp: Mapping, box: Box):
    """The 2^k corners of the box over its k uncertain parameters, named by the sign of each
    parameter of UNCERTAIN in order ('+', '-', or '0' for one taken as known)."""
    names = box.uncertain()
    out = []
    for signs in itertools.product((-1, 1), repeat=len(names)):
        sign = dict(zip(names, signs))
        p = dict(pp)
        scale = {}
        for name in UNCERTAIN:
            s = sign.get(name, 0)
            p[name] = [v * (1 + s * box.rel(name)) for v in pp[name]]
            scale[name] = 1 + s * box.rel(name)
        tag = ''.join({1: '+', -1: '-', 0: '0'}[sign.get(name, 0)] for name in UNCERTAIN)
        out.append((f'corner{tag}', p, scale))
    return out


def acceptance_plants(pp: Mapping, box: Box):
    """The robustness section's plants by default: RANDOM_PLANTS drawn with SEED, then the
    box's corners."""
    return random_plants(pp, RANDOM_PLANTS, SEED, box) + corner_plants(pp, box)


def batch_pairs(pp: Mapping, cp: Mapping, plants, workers: int, failing_actuator: int = 2
                ) -> list[tuple[str, dict, dict]]:
    """(name, both, fail) of every plant of ``plants`` under ``cp``: one batch run
    (:func:`rlfj_sim.batch.simulate_batch`, each run equal to :func:`pair`'s) per scenario;
    in 'fail' actuator ``failing_actuator`` (2: the paper's) of every joint fails at 3 s."""
    n = len(pp['joints'])
    scales = np.array([[np.broadcast_to(np.asarray(scale[name], float), (n,))
                        for name in UNCERTAIN] for _, _, scale in plants])
    faults = paper_failure(pp['joints'], failing_actuator)
    both, fail = (simulate_batch(pp, cp, gain_row(cp)[None], scales, f, workers=workers)
                  for f in ((), faults))
    return [(name, {k: v[0, i] for k, v in both.items()}, {k: v[0, i] for k, v in fail.items()})
            for i, (name, _, _) in enumerate(plants)]


# --- checks ------------------------------------------------------------------------------------
class Report:
    def __init__(self):
        self.rows = []

    def check(self, label: str, value: float, ok: bool, rule: str) -> bool:
        self.rows.append(ok)
        print(f"  [{'PASS' if ok else 'FAIL'}] {label:58s} {value:12.4g}   ({rule})", flush=True)
        return ok


def paper_setting_checks(rep: Report, both: dict, fail: dict, tag: str) -> None:
    rep.check(f'{tag} both: max|e_L| over [1,10] s [rad]', both['max_e_1_10'],
              both['max_e_1_10'] <= 1e-3, '<= 1e-3')
    rep.check(f'{tag} act.2 fails at 3 s: max|e_L| over [4,10] s [rad]', fail['max_e_4_10'],
              fail['max_e_4_10'] <= 5e-3, '<= 5e-3')
    ratio = fail['rms_um1_4_10'] / both['rms_um1_4_10']
    rep.check(f'{tag} RMS u_m1 [4,10] s, fail / both', ratio, ratio >= 1.8, '>= 1.8')
    r = both['rms_tau_ratio_1_3']
    rep.check(f'{tag} both: RMS tau_1 / RMS tau_2 over [1,3] s', r, 0.95 <= r <= 1.05,
              'in [0.95, 1.05]')
    for run, label in ((both, 'both'), (fail, 'fail')):
        for i in (1, 2):
            tv = run[f'tv_um{i}_per_s']
            rep.check(f'{tag} {label}: total variation of u_m{i} [1,10] s [N m/s]', tv,
                      tv <= 100.0, '<= 100')
        rep.check(f'{tag} {label}: last sample at the torque limit [s]',
                  run['last_at_limit_s'], run['last_at_limit_s'] < 0.5, '< 0.5 (none after)')


def load(config: Path):
    pp = node_params(config, 'plant')
    cp = node_params(config, 'controller')
    return pp, cp


def section_nominal(rep: Report, config: Path) -> None:
    print(f'\n== nominal: the paper\'s setting, {config.name}, offline at 1 kHz')
    pp, cp = load(config)
    both, fail = pair(pp, cp)
    paper_setting_checks(rep, both, fail, 'nominal')


def section_robust(rep: Report, config: Path, count: int, seed: int, corners: bool,
                   workers: int, verbose: bool = True, true_model: bool = False,
                   limit: bool = True, bound: bool = False,
                   true_model_at: float | None = None, failing_actuator: int = 2
                   ) -> tuple[str, Mapping] | None:
    pp, cp = load(config)
    rating = max(pp['torque_limit_Nm'])
    if not limit:
        pp, cp = without_torque_limit(pp, cp)
    box = Box.from_params(cp)
    print(f'\n== robust: {config.name} on {count} random plants (seed {seed})'
          + (f' + the {2 ** len(box.uncertain())} corners of the box' if corners else '')
          + f', {workers} processes; uncertain +/-{cp["uncertainty"]:g}: '
          + ', '.join(box.uncertain())
          + ('' if limit else '; WITHOUT any torque limit (plant or command clip)')
          + ('' if failing_actuator == 2
             else f'; "fail": actuator {failing_actuator} fails at 3 s, not 2'))
    plants = random_plants(pp, count, seed, box) + (corner_plants(pp, box) if corners else [])
    t0 = time.perf_counter()
    results = batch_pairs(pp, cp, plants, workers, failing_actuator)
    print(f'  {len(plants)} plants x 2 runs in {time.perf_counter() - t0:.0f} s wall '
          '(batch simulator' + (', one law per length measured for the runs rebuilt on it'
                                if cp['identify_link_length'] else '') + ')')
    if cp['identify_link_length']:
        print(f'  {length_measurements(cp, plants)}')
    if cp['load_split'] != 'windup':
        print(f'  {spring_fits(cp, plants, workers)}')
    scales = {name: {k: np.round(v, 3).tolist() for k, v in s.items()} for name, _, s in plants}
    if verbose:
        for name, b, f in results:
            print(f'    {name:16s} both {b["max_e_1_10"]:10.4g}  fail {f["max_e_4_10"]:10.4g} rad'
                  f'  last at limit {max(b["last_at_limit_s"], f["last_at_limit_s"]):6.3g} s')
    div = [r[0] for r in results if diverged(r[1], r[2])]
    good = [r[0] for r in results if meets_figures(r[1], r[2])]
    print(f'  plants meeting every robustness figure: {len(good)} of {len(results)} '
          f"({sum(g.startswith('random') for g in good)} of {count} random)")
    if true_model and len(good) < len(results):
        print(f"  {true_model_split(cp, [p for p in plants if p[0] not in good], workers)}")
    if true_model_at is not None:
        print(f'  {switched_split(cp, plants, good, true_model_at, workers)}')
    rep.check('robust: runs diverged (count)', len(div), not div, '0')
    if not limit:           # bounded errors need not mean torques an actuator can give
        def largest(r):
            return max(r[1]['max_u_1_10'], r[2]['max_u_1_10'])
        big = max(results, key=largest)
        beyond = sum(largest(r) > rating for r in results)
        print(f'  commands beyond the {rating:g} N m rating over [1, 10] s: {beyond} of '
              f'{len(results)} plants; the largest {largest(big):.4g} N m ({big[0]})')
    if div and limit:
        diverged_plants = [p for p in plants if p[0] in div]
        print(f'  {unlimited_split(pp, cp, diverged_plants, workers, failing_actuator)}')
    if bound and len(good) < len(results):
        failing = [p for p in plants if p[0] not in good]
        late = [p for p in plants if p[0] in {r[0] for r in results
                                              if not r[2]['max_e_4_10'] <= 5e-2}]
        splits = [bound_split(cp, failing, div, workers), bound_split(cp, failing, div, workers,
                                                                      windup_gap=0.0)]
        if late:
            splits.append(failure_split(cp, late, workers))
        for text, _ in splits:
            print(f'  {text}')
        from rlfj_sim.failure_bound import split_text
        equal_share = sorted(set().union(*(names for _, names in splits)))
        print(f'  of the {len(failing)} failing, shown impossible for any controller: '
              f'{len(splits[0][1])}; for any controller whose windups follow (3.7) in the '
              f'start-up and that shares the load by {split_text(cp)} at the failure: '
              f'{len(equal_share)} ({", ".join(equal_share) or "none"})')
    last = max(max(r[1]['last_at_limit_s'], r[2]['last_at_limit_s']) for r in results)
    rep.check('robust: last sample at the torque limit, all runs [s]', last, last < 1.0,
              '< 1 (none after)')
    worst_both = max(results, key=lambda r: r[1]['max_e_1_10'])
    worst_fail = max(results, key=lambda r: r[2]['max_e_4_10'])
    rep.check(f'robust both: max|e_L| [1,10] s, worst = {worst_both[0]}',
              worst_both[1]['max_e_1_10'], worst_both[1]['max_e_1_10'] <= 2e-2, '<= 2e-2')
    rep.check(f'robust fail: max|e_L| [4,10] s, worst = {worst_fail[0]}',
              worst_fail[2]['max_e_4_10'], worst_fail[2]['max_e_4_10'] <= 5e-2, '<= 5e-2')
    for name in dict.fromkeys((worst_both[0], worst_fail[0])):
        print(f'  {name}: parameter scale {scales[name]}')
    rnd = [r for r in results if r[0].startswith('random')]
    worst_rnd = max(rnd, key=lambda r: max(r[1]['max_e_1_10'], r[2]['max_e_4_10']))
    print(f'  worst of the random plants: {worst_rnd[0]} (both {worst_rnd[1]["max_e_1_10"]:.4g},'
          f' fail {worst_rnd[2]["max_e_4_10"]:.4g} rad); scale {scales[worst_rnd[0]]}')
    return worst_rnd[0], dict(plants[[p[0] for p in plants].index(worst_rnd[0])][1])


def length_measurements(cp: Mapping, plants) -> str:
    """identify_link_length: the link length the law measures at its second sample on each
    plant (two samples of a run), against the plant's, and on how many it rebuilt itself."""
    errors, rebuilt = [], 0
    for _, p, _ in plants:
        law = first_fall(p, cp)
        if law.measured_length_m is not None:
            errors.append(abs(law.measured_length_m / p['link_length_m'][0] - 1.0))
        rebuilt += law.identified_length_m is not None
    return (f'link length measured at the second sample on {len(errors)} of {len(plants)} '
            f'plants, relative error at most {max(errors, default=math.nan):.2g}; the law '
            f'rebuilt on it on {rebuilt} (the lengths its plans cover)')


def _spring_fit_error(p: Mapping, cp: Mapping) -> tuple[float, float, float, bool]:
    """load_split 'torque' or 'travel': after a run of the start-up (both actuators), the
    largest relative error of the law's fitted K_bar_i / K_bar_hat_i against the plant's, the
    largest ratio of an error to its bound (core/motor_fit.py), the largest bound relative to
    the fitted spring, and whether every fit was taken."""
    from rlfj_sim.offline import lockstep, setup
    plant, law, _ = setup(p, cp)
    lockstep(plant, law, int(round(cp['startup_s'] / plant.dt)) + 1, lambda *a: None)
    true = model_from_params(p)
    truth = np.stack([true.act1.K_bar / law.nominal.act1.K_bar,
                      true.act2.K_bar / law.nominal.act2.K_bar])
    fit = law.motor_fit
    ratio, bound = fit.relative()
    return (float(np.max(np.abs(fit.kappa() / truth - 1.0))),
            float(np.max(np.abs(ratio - truth) / bound)), float(np.max(bound / ratio)),
            not fit.not_taken().any())


def spring_fits(cp: Mapping, plants, workers: int) -> str:
    """load_split 'torque' or 'travel': how well the start-up's fit (core/motor_fit.py) finds
    each plant's springs, and how its error compares with the bound it gives (single runs of
    the start-up)."""
    from rlfj_sim.pool import ordered_map
    rows = list(ordered_map(partial(_spring_fit_error, cp=cp), [p for _, p, _ in plants],
                            workers))
    errors, to_bound, widths, taken = (np.array(c) for c in zip(*rows))
    worst = int(np.argmax(errors))
    return (f'springs fitted over the start-up (load_split {cp["load_split"]}) on '
            f'{len(plants)} plants: '
            f'K_bar_i / K_bar_hat_i within {errors[worst]:.2g} relative of the plant\'s '
            f'(largest on {plants[worst][0]}); every error at most {to_bound.max():.2g} of its '
            f'bound, the bounds at most {widths.max():.2g} of the fitted spring; taken on '
            f'{int(taken.sum())} of {len(plants)}')


def meets_figures(both: Mapping, fail: Mapping) -> bool:
    """Every robustness figure of issue 3 on one plant: finite, max|e_L| <= 2e-2 rad over
    [1, 10] s with both actuators and <= 5e-2 rad over [4, 10] s with actuator 2 failing,
    no sample at the torque limit after 1 s."""
    return bool(both['finite'] and fail['finite'] and both['max_e_1_10'] <= 2e-2
                and fail['max_e_4_10'] <= 5e-2
                and max(both['last_at_limit_s'], fail['last_at_limit_s']) < 1.0)


def diverged(both: Mapping, fail: Mapping) -> bool:
    """A run of either scenario is not finite or leaves q_d by DIVERGED after 1 s."""
    return not (both['finite'] and fail['finite'] and both['max_e_1_10'] < DIVERGED
                and fail['max_e_1_10'] < DIVERGED)


def without_torque_limit(pp: Mapping, cp: Mapping) -> tuple[dict, dict]:
    """The plant and controller parameters with neither the plant's torque limit nor the
    controller's command clip (both 1e9 N m, which no command reaches): the anti-windup never
    counts a deficit (nothing to recover from, its output is the plain law's), but its actuator
    check still finds the failed actuator, and the shares of failure_share_s still move."""
    return (dict(pp, torque_limit_Nm=[1e9] * len(pp['torque_limit_Nm'])),
            dict(cp, command_limit_Nm=[1e9] * len(cp['command_limit_Nm'])))


def unlimited_split(pp: Mapping, cp: Mapping, plants, workers: int,
                    failing_actuator: int = 2) -> str:
    """Why the diverged plants diverge: run them again with neither the plant's torque limit
    nor the controller's command clip. A plant that diverges then too has a closed loop that is
    unstable on it (the gains' doing); one that does not diverges through saturation."""
    still = [r[0] for r in batch_pairs(*without_torque_limit(pp, cp), plants, workers,
                                       failing_actuator)
             if diverged(r[1], r[2])]
    return (f'of the {len(plants)} diverged, without any torque limit (plant or command clip): '
            f'{len(still)} diverge still (loop unstable on the plant), {len(plants) - len(still)}'
            ' do not (saturation)')


def _true_model_verdicts(plant: Mapping, cp: Mapping) -> tuple[bool, bool]:
    """Does the plant meet every figure with itself as the controller's model, under the
    config's start-up plan and under the plan startup_plan's LP makes for it alone?"""
    from rlfj_control.tuning.startup_plan import own_plan
    model = dict(cp, **{k: plant[k] for k in UNCERTAIN},  # the bounds stay relative, around it
                 identify_link_length=False)               # nothing left to measure
    snap, _ = own_plan(model, dict(plant))
    return (meets_figures(*pair(dict(plant), model)),
            meets_figures(*pair(dict(plant), dict(model, startup_shape='snap',
                                                  startup_snap=snap))))


def true_model_split(cp: Mapping, plants, workers: int) -> str:
    """Is what the controller does not know what fails the plants? Run them with the
    controller's model set to the true plant, first under the config's start-up plan, then
    under a plan made for the plant (:func:`rlfj_control.tuning.startup_plan.own_plan`): one
    that then meets every figure fails through what the controller does not know (the model,
    and the plant the shared plan must serve), one that does not fails through its gains, its
    share of the load or the actuators' torque."""
    from rlfj_sim.pool import ordered_map
    rows = list(ordered_map(partial(_true_model_verdicts, cp=cp), [p for _, p, _ in plants],
                            workers))
    still = [name for (name, _, _), row in zip(plants, rows) if not any(row)]
    return (f'of the {len(plants)} failing, with the true plant as the controller\'s model: '
            f'{sum(r[0] for r in rows)} meet every figure; with a start-up plan made for it as '
            f'well (startup_plan\'s LP): {sum(r[1] for r in rows)}; with either, '
            f'{len(plants) - len(still)} meet and {len(still)} fail still'
            + (f" ({', '.join(still)})" if still else ''))


def _switched_verdict(plant: Mapping, cp: Mapping, t_switch: float) -> bool:
    """Does the plant meet every figure when the true plant becomes the controller's model at
    t_switch [s], through the run-time parameter change (rlfj_sim.param_change.SwitchingLaw:
    the run continued, the step faded over change_fade_s)?"""
    from rlfj_sim.batch import Figures
    from rlfj_sim.offline import lockstep, setup
    from rlfj_sim.param_change import SwitchingLaw
    change = dict({k: plant[k] for k in UNCERTAIN}, identify_link_length=False)
    figures = []
    for faults in ((), paper_failure(plant['joints'])):
        run, law, steps = setup(plant, cp, faults)
        figures.append(Figures((), plant['torque_limit_Nm']))
        with np.errstate(all='ignore'):
            lockstep(run, SwitchingLaw(cp, t_switch, change, first=law), steps, figures[-1])
    return meets_figures(*(f.result() for f in figures))


def switched_split(cp: Mapping, plants, good, t_switch: float, workers: int) -> str:
    """Would a model measured during the run serve more plants? Every plant run again with
    the true plant switched in as the model at t_switch (:func:`_switched_verdict`), an upper
    bound for any identification of the model by then; ``good``: the names that meet every
    figure without it."""
    from rlfj_sim.pool import ordered_map
    rows = ordered_map(partial(_switched_verdict, cp=cp, t_switch=t_switch),
                       [p for _, p, _ in plants], workers)
    now = {name for (name, _, _), ok in zip(plants, rows) if ok}
    good = set(good)
    return (f'with the true plant switched in as the controller\'s model at {t_switch:g} s (a '
            f'run-time parameter change, faded over change_fade_s): {len(now)} of {len(plants)} '
            f"meet every figure; gained {sorted(now - good) or 'none'}, lost "
            f"{sorted(good - now) or 'none'}")


def bound_split(cp: Mapping, plants, diverged_names, workers: int,
                windup_gap: float | None = None) -> tuple[str, list]:
    """Which failing plants can the start-up figure be met on at all? startup_bound's verdict
    for each (the plant's torque limit, |e_L| <= 2e-2 rad on [1, 1.3] s from the paper's
    initial state; windups free, or with ``windup_gap`` 0 equal as the paper's cascade makes
    them (3.7)): impossible (its lower bound is above the limit), an input that does it found,
    or undecided. Returns (the line, the names shown impossible)."""
    from rlfj_sim.startup_bound import start_verdict
    from rlfj_sim.verdicts import counted_verdicts
    counts, impossible, limit = counted_verdicts(
        partial(start_verdict, cp=cp, windup_gap=windup_gap), plants, workers)
    inputs = 'any input' if windup_gap is None else f'windups within {windup_gap:g} rad (3.7)'
    return (f'of the {len(plants)} failing, startup_bound ({inputs}, within +/-{limit:g} N m): '
            f'{counts}; of the {len(diverged_names)} diverged, '
            f'{sum(n in impossible for n in diverged_names)} impossible', impossible)


def failure_split(cp: Mapping, plants, workers: int) -> tuple[str, list]:
    """Which plants that miss the failure figure could meet it at all after the config's share
    of the load? failure_bound's verdict for each (actuator 1 alone within the plant's limit,
    |e_L| <= 5e-2 rad on [4, 5] s, from exact tracking with equal windups (3.7), or equal
    torques with load_split 'torque', or torques inverse to the springs with 'travel', when
    actuator 2 fails at 3 s). Returns (the line, the names shown impossible)."""
    from rlfj_sim.failure_bound import failure_verdict, split_text
    from rlfj_sim.verdicts import counted_verdicts
    counts, impossible, limit = counted_verdicts(partial(failure_verdict, cp=cp), plants,
                                                 workers)
    return (f'of the {len(plants)} missing the failure figure, failure_bound (actuator 1 alone '
            f'within +/-{limit:g} N m after {split_text(cp)}): {counts}', impossible)


def section_two_link(rep: Report, config: Path) -> None:
    print(f'\n== two_link: {config.name}, nominal plant, offline at 1 kHz')
    pp, cp = load(config)
    both, fail = pair(pp, cp)
    paper_setting_checks(rep, both, fail, '2-link')


def section_baseline(rep: Report, config: Path, worst: tuple[str, Mapping]) -> None:
    name, pp = worst
    print(f'\n== baseline: robust ({config.name}) vs pd_gravity on the worst random plant {name}')
    _, cp = load(config)
    rob = pair(pp, cp)
    base = pair(pp, dict(cp, law='pd_gravity'))
    print(f"  {'':12s} {'robust':>12s} {'pd_gravity':>12s}")
    for label, key, k in (('both [1,10]', 'max_e_1_10', 0), ('fail [4,10]', 'max_e_4_10', 1)):
        print(f'  {label:12s} {rob[k][key]:12.4g} {base[k][key]:12.4g}   max|e_L| [rad]')
    for k, label in ((0, 'both'), (1, 'fail')):
        key = 'max_e_1_10' if k == 0 else 'max_e_4_10'
        rep.check(f'robust beats baseline on {name} ({label}): baseline / robust',
                  base[k][key] / rob[k][key], rob[k][key] < base[k][key], '> 1')


def section_ros(rep: Report, config: Path, tag: str) -> None:
    import tempfile
    from rlfj_control.tuning.tune import ros_runs
    print(f'\n== ros: {config.name}, nominal plant, ROS lockstep at 1 kHz (bringup, real DDS)')
    pp, cp = load(config)
    model = model_from_params(pp)
    with tempfile.TemporaryDirectory(prefix='rlfj_check_ros_') as out:
        t0 = time.perf_counter()
        traces = ros_runs(config, Path(out), pp)
        print(f'  2 bringup runs in {time.perf_counter() - t0:.0f} s wall')
    runs = {}
    for name, trace in traces.items():
        offline = simulate(pp, cp, paper_failure(pp['joints']) if name == 'fail' else [])
        dx = float(np.max(np.abs(trace.x - offline.x)))
        du = float(np.max(np.abs(trace.command - offline.command)))
        rep.check(f'{tag} {name}: ROS vs offline, max |state difference|', dx, dx <= 1e-9,
                  '<= 1e-9')
        print(f'  {name}: max |command difference| ROS vs offline {du:.3g} N m')
        runs[name] = run_figures(trace, pp['torque_limit_Nm'], model)
    paper_setting_checks(rep, runs['both'], runs['fail'], tag)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='check_issue3', description=__doc__.splitlines()[0])
    ap.add_argument('--config', type=Path, default=ROOT / 'config' / 'tuned.yaml')
    ap.add_argument('--robust-config', type=Path, default=ROBUST_CONFIG,
                    help='config for the robustness and baseline sections (default: '
                         'config/robust.yaml, the second config; --config is for the '
                         'nominal figures)')
    ap.add_argument('--two-link-config', type=Path, default=ROOT / 'config' / 'two_link.yaml')
    ap.add_argument('--only', action='append',
                    choices=('nominal', 'robust', 'two_link', 'baseline', 'ros'))
    ap.add_argument('--plants', type=int, default=RANDOM_PLANTS)
    ap.add_argument('--seed', type=int, default=SEED)
    ap.add_argument('--no-corners', action='store_true')
    ap.add_argument('--workers', type=int, default=2)
    ap.add_argument('--true-model', action='store_true',
                    help="robust section: run the failing plants again with the true plant as "
                         "the controller's model, under the config's start-up plan and under one "
                         "made for the plant (about 10 s per plant)")
    ap.add_argument('--true-model-at', type=float, default=None, metavar='T',
                    help="robust section: run every plant again with the true plant switched in "
                         "as the controller's model at T s (a run-time parameter change): what a "
                         "model measured by then could serve at most (single runs, about 11 "
                         "min)")
    ap.add_argument('--bound', action='store_true',
                    help='robust section: startup_bound\'s verdict on each failing plant '
                         '(can any input within the torque limit meet the start-up figure, '
                         'and one with equal windups (3.7)?), and failure_bound\'s on each '
                         'plant that misses the failure figure (can actuator 1 alone recover '
                         'after the config\'s share?); several minutes')
    ap.add_argument('--no-torque-limit', action='store_true',
                    help='robust section: every plant without any torque limit (plant limit and '
                         'command clip off): does the closed loop itself stay stable on it?')
    ap.add_argument('--failing-actuator', type=int, choices=(1, 2), default=2,
                    help="robust section: the actuator of every joint that fails at 3 s in the "
                         "'fail' runs (default 2, the paper's scenario; 1 is its mirror case, "
                         "with the same figures and limits)")
    args = ap.parse_args(argv)
    if args.failing_actuator != 2 and (args.bound or args.true_model
                                       or args.true_model_at is not None):
        ap.error('--failing-actuator 1 goes with none of --bound, --true-model, '
                 '--true-model-at: they run actuator 2 failing (the paper\'s scenario)')
    only = set(args.only or ('nominal', 'robust', 'two_link', 'baseline', 'ros'))
    rcfg = args.robust_config
    rep = Report()
    t0 = time.perf_counter()
    if 'nominal' in only:
        section_nominal(rep, args.config)
    worst = None
    if only & {'robust', 'baseline'}:
        if 'robust' in only:
            worst = section_robust(rep, rcfg, args.plants, args.seed, not args.no_corners,
                                   args.workers, true_model=args.true_model,
                                   limit=not args.no_torque_limit, bound=args.bound,
                                   true_model_at=args.true_model_at,
                                   failing_actuator=args.failing_actuator)
        else:
            worst = section_robust(Report(), rcfg, args.plants, args.seed, False, args.workers)
    if 'two_link' in only:
        section_two_link(rep, args.two_link_config)
    if 'baseline' in only and worst is not None:
        section_baseline(rep, rcfg, worst)
    if 'ros' in only:
        section_ros(rep, args.config, 'ROS')
        section_ros(rep, args.two_link_config, 'ROS 2-link')
    print(f'\n{sum(rep.rows)}/{len(rep.rows)} checks pass ({time.perf_counter() - t0:.0f} s)')
    return 0 if all(rep.rows) else 1


if __name__ == '__main__':
    sys.exit(main())
