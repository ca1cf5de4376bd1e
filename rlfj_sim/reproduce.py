"""Reproduce the paper's Section V (Fig. 2, Fig. 3) and the load sharing of Section IV.

``python -m rlfj_sim.reproduce --out docs/figures`` runs every case of docs/reproduction.md,
prints every number the document quotes and writes its figures (PNG), each laid out as the
paper's Fig. 2 / Fig. 3: (a) link position error e_L, (b) link velocity error de_L, (c) torque
of actuator 1, (d) torque of actuator 2.

Two ways of closing the loop, both on the same core (model, law, disturbances, torque limit):

* :func:`sampled_run`, 1 kHz: the offline simulator :func:`rlfj_sim.offline.simulate`, i.e. the
  lockstep ROS loop's arithmetic (RK4 plant, command held over each period).
* :func:`continuous_run`: the law evaluated continuously, as the paper's simulation does, with
  plant and law integrated together by :func:`scipy.integrate.solve_ivp` (an implicit method:
  the closed loop is stiff), the integration stopped once |e_L| exceeds a bound (divergence).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
from scipy.integrate import solve_ivp

from rlfj_control.analysis.figures import Run as Panels, plot_fig23
from rlfj_control.core.config import node_params
from rlfj_control.core.law import make_law, trajectory_from_params
from rlfj_control.core.metrics import max_abs, rms, window
from rlfj_control.core.params import NODE_PARAMS, ParameterError, validate

from .offline import simulate
from .plant import FaultAction, Plant

FAULT_TIME_S = 3.0          # Section V: actuator 2 fails at t = 3 s
STOP_RAD = 10.0             # continuous runs stop once |e_L| exceeds this (default) [rad]
VARIANT_S = 3.0             # duration of the runs that vary the paper's open choices [s]
LIMITED_STOP_RAD = 100.0    # ... with the torque limit (bounded torques: lost, not exploding)


@dataclass
class ClosedLoop:
    """One closed-loop run, one row per output time: the four panels of Fig. 2 / Fig. 3 and
    the spring torques tau_i = K_bar_i z_i (4.2) of Section IV."""

    name: str
    t: np.ndarray           # (N,) [s]
    e_L: np.ndarray         # (N, n) [rad]
    de_L: np.ndarray        # (N, n) [rad/s]
    u_m1: np.ndarray        # (N, n) torque applied by actuator 1 at t (limited, 0 if failed) [N m]
    u_m2: np.ndarray        # (N, n) [N m]
    tau1: np.ndarray        # (N, n) K_bar_1 z_1 (4.2) [N m]
    tau2: np.ndarray        # (N, n) [N m]
    fault_time: float | None
    stopped_at: float | None = None    # continuous run: time |e_L| passed stop_rad
    stop_rad: float = math.inf
    wall_s: float = math.nan


def load(path: str, **controller_overrides) -> tuple[dict, dict]:
    """Validated (plant, controller) parameters of a params file, the controller's with
    ``controller_overrides`` (e.g. law='pd_gravity') checked against the same specs."""
    pp = node_params(path, 'plant')
    cp = node_params(path, 'controller')
    cp = validate(NODE_PARAMS['controller'], {**cp, **controller_overrides},
                  section=f'{path} controller with {controller_overrides}')
    return pp, cp


def with_model(pp: Mapping, cp: Mapping, **model_overrides) -> tuple[dict, dict]:
    """Plant and controller with the same model parameters changed: the plant's truth and the
    controller's nominal model stay equal (the '/**' section of a params file)."""
    return (validate(NODE_PARAMS['plant'], {**pp, **model_overrides}, section='plant'),
            validate(NODE_PARAMS['controller'], {**cp, **model_overrides}, section='controller'))


def _faults(fault_time: float | None) -> list[FaultAction]:
    return [] if fault_time is None else [FaultAction(fault_time, 0, 2, True, 'reproduce')]


def _finish(name, plant: Plant, cp: Mapping, t, x, u1, u2, fault_time, stopped_at,
            wall) -> ClosedLoop:
    n = plant.n
    q, dq, q_m1, _, q_m2, _ = (x[:, k * n:(k + 1) * n] for k in range(6))
    q_d, dq_d, _, _ = trajectory_from_params(cp)(t[:, None])
    tau1, tau2 = plant.model.spring_torques(q, q_m1, q_m2)
    return ClosedLoop(name, t, q_d - q, dq_d - dq, u1, u2, tau1, tau2, fault_time,
                      stopped_at=stopped_at, wall_s=wall)


def sampled_run(name: str, pp: Mapping, cp: Mapping, fault_time: float | None = None) -> ClosedLoop:
    """The loop at the plant's rate (1 kHz): :func:`rlfj_sim.offline.simulate`. The torque
    shown at t_k is the one held over [t_k, t_k+1)."""
    w = time.perf_counter()
    tr = simulate(pp, cp, _faults(fault_time))
    wall = time.perf_counter() - w
    plant = Plant.from_params(pp)
    return _finish(name, plant, cp, tr.t[:-1], tr.x[:-1], tr.applied[1:, 0], tr.applied[1:, 1],
                   fault_time, None, wall)


def continuous_run(name: str, pp: Mapping, cp: Mapping, fault_time: float | None = None,
                   torque_limit: bool = True, duration: float | None = None,
                   method: str = 'Radau', rtol: float = 1e-8, output_dt: float = 1e-3,
                   stop_rad: float = STOP_RAD) -> ClosedLoop:
    """The law evaluated continuously: x_dot = f(x, sat(u(t, x)), T(t)) integrated with
    solve_ivp, the model :meth:`RLFJModel.derivative`, the law's own ``step`` called at the
    integrator's times, the disturbances (5.3) of :class:`Disturbances`, the applied torque
    clipped to the plant's limit (``torque_limit``; else unlimited) and zero for a failed
    actuator, as in :meth:`Plant.step`. Stops when |e_L| > ``stop_rad``;
    ``rtol`` (atol = rtol / 100) and ``method`` are solve_ivp's."""
    plant = Plant.from_params(pp)
    law = make_law(cp)
    model, dist, n = plant.model, plant.disturbances, plant.n
    lim = plant.torque_limit if torque_limit else np.full(2, np.inf)
    duration = pp['duration_s'] if duration is None else duration

    def applied(t, x, failed2):
        out = law.step(t, *x.reshape(6, n))
        u1 = np.clip(out.u_m[0], -lim[0], lim[0])
        u2 = np.zeros(n) if failed2 else np.clip(out.u_m[1], -lim[1], lim[1])
        return u1, u2, out.e_L

    def rhs(t, x, failed2):
        u1, u2, _ = applied(t, x, failed2)
        return model.derivative(x, u1, u2, *dist(t, n))

    def diverged(t, x, failed2):
        return stop_rad - float(np.max(np.abs(law.trajectory(t)[0] - x[:n])))
    diverged.terminal = True

    cuts = [0.0] + ([fault_time] if fault_time is not None and fault_time < duration else []) \
        + [duration]
    ts, xs, u1s, u2s = [], [], [], []
    x0, stopped_at = plant.x.copy(), None
    w = time.perf_counter()
    for seg, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        failed2 = seg == 1
        t_eval = np.arange(round(a / output_dt), round(b / output_dt) + 1) * output_dt
        t_eval = t_eval[(t_eval >= a) & (t_eval <= b)]
        sol = solve_ivp(rhs, (a, b), x0, method=method, t_eval=t_eval, events=diverged,
                        rtol=rtol, atol=rtol * 1e-2, args=(failed2,))
        keep = slice(None) if seg == 0 else slice(1, None)     # the cut time once
        ts.append(sol.t[keep])
        xs.append(sol.y.T[keep])
        for t, x in zip(sol.t[keep], sol.y.T[keep]):
            u1, u2, _ = applied(t, x, failed2)
            u1s.append(u1)
            u2s.append(u2)
        if sol.status == 1:
            stopped_at = float(sol.t_events[0][0])
            break
        if sol.status != 0:
            raise RuntimeError(f'{name}: solve_ivp failed at t = {sol.t[-1]:g} s: {sol.message}')
        x0 = sol.y[:, -1]
    wall = time.perf_counter() - w
    run = _finish(name, plant, cp, np.concatenate(ts), np.concatenate(xs), np.array(u1s),
                  np.array(u2s), fault_time, stopped_at, wall)
    run.stop_rad = stop_rad
    return run


def first_sample_bound(pp: Mapping, t: np.ndarray) -> np.ndarray:
    """Bound on |e_L continuous - e_L sampled| (single link) while both loops command the
    limit u_lim from the first sample on, so that they differ only by u_m(0) = 0 held over
    [0, dt): rotor velocity difference <= u_lim dt / J_i (B and the spring only reduce it),
    spring torque difference K_bar_i u_lim dt t / J_i, link angle difference
    <= sum_i K_bar_i u_lim dt t^3 / (6 J_i M), M = m L^2."""
    M = pp['link_mass_kg'][0] * pp['link_length_m'][0] ** 2
    kbar_over_J = sum(pp[f'K{i}_Nm_per_rad'][0] * pp[f'gear_ratio_{i}'][0] / pp[f'J{i}_kgm2'][0]
                      for i in (1, 2))
    return kbar_over_J * pp['torque_limit_Nm'][0] * pp['dt_s'] * t ** 3 / (6.0 * M)


def first_time_above(run: ClosedLoop, bound: float) -> float:
    """First output time with |e_L| > bound [s]; nan if never."""
    idx = np.flatnonzero(np.max(np.abs(run.e_L), axis=1) > bound)
    return float(run.t[idx[0]]) if idx.size else math.nan


def figures_of(run: ClosedLoop, limit_Nm: float) -> dict[str, float]:
    """The numbers docs/reproduction.md quotes for one run (windows [start, end) s; 'at limit'
    counts the torque samples with |u_mi| >= limit_Nm, so also the unlimited runs' excess)."""
    t, tf = run.t, run.fault_time
    u = np.concatenate((run.u_m1, run.u_m2), axis=1)          # (N, 2 n)
    end = math.inf
    after_1s = t >= 1.0
    tv = np.sum(np.abs(np.diff(u[after_1s], axis=0)), axis=0)   # per actuator and joint
    f = {
        'simulated_to_s': float(t[-1]),
        'max_abs_e_L_0_to_3s_rad': max_abs(run.e_L, window(t, 0.0, FAULT_TIME_S)),
        'max_abs_e_L_1_to_3s_rad': max_abs(run.e_L, window(t, 1.0, FAULT_TIME_S)),
        'max_abs_e_L_1s_to_end_rad' if tf is None else 'max_abs_e_L_4s_to_end_rad':
            max_abs(run.e_L, window(t, 1.0 if tf is None else tf + 1.0, end)),
        'max_abs_de_L_1s_to_end_rad_s': max_abs(run.de_L, window(t, 1.0, end)),
        'rms_u_m1_4s_to_end_Nm': rms(run.u_m1, window(t, 4.0, end)),
        'rms_u_m2_4s_to_end_Nm': rms(run.u_m2, window(t, 4.0, end)),
        'max_abs_u_m_Nm': float(np.max(np.abs(u))),
        'time_of_max_abs_u_m_s': float(t[np.argmax(np.max(np.abs(u), axis=1))]),
        'max_abs_u_m_1s_to_end_Nm': max_abs(u, after_1s),
        'total_variation_u_m_1s_to_end_Nm_per_s':
            float(np.max(tv)) / (t[-1] - 1.0) if t[-1] > 1.0 else math.nan,
        'share_at_limit_after_0.5s': float(np.mean(np.abs(u[t >= 0.5]) >= limit_Nm))
            if np.any(t >= 0.5) else math.nan,
        'first_abs_e_L_above_0.01rad_s': first_time_above(run, 0.01),
        'first_abs_e_L_above_0.1rad_s': first_time_above(run, 0.1),
        'first_abs_e_L_above_1rad_s': first_time_above(run, 1.0),
    }
    if run.stopped_at is not None:
        f[f'stopped_abs_e_L_above_{run.stop_rad:g}rad_at_s'] = run.stopped_at
    return f


def sharing_of(run: ClosedLoop) -> dict[str, float]:
    """Section IV: RMS tau_1 / RMS tau_2 (tau_i = K_bar_i z_i, (4.2)) and RMS u_m1 / RMS u_m2
    over [1, 3) s (both actuators operating, after the start-up)."""
    m = window(run.t, 1.0, FAULT_TIME_S)
    return {'rms_tau1_over_rms_tau2_1_to_3s': rms(run.tau1, m) / rms(run.tau2, m),
            'rms_u_m1_over_rms_u_m2_1_to_3s': rms(run.u_m1, m) / rms(run.u_m2, m),
            'rms_tau1_1_to_3s_Nm': rms(run.tau1, m), 'rms_tau2_1_to_3s_Nm': rms(run.tau2, m)}


def panels(run: ClosedLoop, spring: bool = False, label: str | None = None,
           since: float = 0.0) -> Panels:
    """The run from t = ``since`` on as the four panels of Fig. 2 / Fig. 3; (c), (d) the
    applied actuator torques u_mi, or with ``spring`` the torques tau_i = K_bar_i z_i (4.2)
    they supply to the link."""
    m = run.t >= since
    tau = (run.tau1, run.tau2) if spring else (run.u_m1, run.u_m2)
    return Panels(run.name if label is None else label, run.t[m], run.e_L[m], run.de_L[m],
                  tau[0][m], tau[1][m], fault_time=run.fault_time)


def print_figures(run: ClosedLoop, figures: dict[str, float]) -> None:
    print(f'{run.name}  (wall {run.wall_s:.1f} s)')
    for k, v in figures.items():
        print(f'  {k:40s} {v:.5g}')


def unequal(pp: Mapping, cp: Mapping) -> tuple[dict, dict]:
    """The actuators of (5.1) made unequal, K_bar_1 = 2 K_bar_2 (K_bar_i = K_i Gamma_i, (2.4)),
    with the total stiffness K_bar_1 + K_bar_2 = 20 N m/rad of (5.1) kept: K_1 = 40/3,
    K_2 = 20/3 N m/rad, Gamma_i = 1. Everything else as the given parameters."""
    K_T = np.asarray(pp['K1_Nm_per_rad']) + np.asarray(pp['K2_Nm_per_rad'])
    return with_model(pp, cp, K1_Nm_per_rad=list(K_T * 2 / 3), K2_Nm_per_rad=list(K_T / 3))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m rlfj_sim.reproduce',
                                 description=__doc__.splitlines()[0])
    ap.add_argument('--out', default='docs/figures', help='directory for the PNG figures')
    ap.add_argument('--config-dir', default='config', help='where paper.yaml, tuned.yaml are')
    args = ap.parse_args(argv)
    cfg = Path(args.config_dir)
    try:
        paper = load(str(cfg / 'paper.yaml'))
        tuned = load(str(cfg / 'tuned.yaml'))
        baseline = load(str(cfg / 'paper.yaml'), law='pd_gravity')
    except ParameterError as exc:
        print(f'reproduce: {exc}', file=sys.stderr)
        return 2
    out = Path(args.out)
    limit = float(paper[0]['torque_limit_Nm'][0])
    cases = [
        ('paper_continuous', 'paper.yaml, continuous time, +/-50 N m',
         lambda name, tf: continuous_run(name, *paper, tf, stop_rad=LIMITED_STOP_RAD)),
        ('paper_continuous_unlimited', 'paper.yaml, continuous time, no torque limit',
         lambda name, tf: continuous_run(name, *paper, tf, torque_limit=False)),
        ('paper_1kHz', 'paper.yaml, 1 kHz', lambda name, tf: sampled_run(name, *paper, tf)),
        ('tuned_1kHz', 'tuned.yaml, 1 kHz', lambda name, tf: sampled_run(name, *tuned, tf)),
        ('baseline_1kHz', 'baseline pd_gravity, 1 kHz',
         lambda name, tf: sampled_run(name, *baseline, tf)),
    ]
    runs = {}
    for key, title, run_case in cases:
        for fig, tf, what in (('fig2', None, 'both actuators'),
                              ('fig3', FAULT_TIME_S, 'actuator 2 fails at 3 s')):
            run = run_case(f'{title}, {what}', tf)
            if tf is not None and run.t[-1] < tf:
                print(f'{run.name}: stopped before the failure, the same run as {key}_fig2')
                continue
            figures = figures_of(run, limit)
            if tf is None and run.t[-1] >= FAULT_TIME_S:
                figures.update(sharing_of(run))
            if tf is not None:
                both = figures_of(runs[key, 'fig2'], limit)['rms_u_m1_4s_to_end_Nm']
                figures['rms_u_m1_4s_to_end_fail_over_both'] = \
                    figures['rms_u_m1_4s_to_end_Nm'] / both
            print_figures(run, figures)
            plot_fig23([panels(run)], out / f'{key}_{fig}.png', run.name)
            if key == 'tuned_1kHz':      # after the start-up, where the paper's scale is
                plot_fig23([panels(run, since=1.0)], out / f'{key}_{fig}_from_1s.png',
                           run.name + ', from t = 1 s')
            runs[key, fig] = run
    for fig in ('fig2', 'fig3'):
        ct, zoh = runs['paper_continuous', fig], runs['paper_1kHz', fig]
        m = min(len(ct.t), len(zoh.t))
        assert np.allclose(ct.t[:m], zoh.t[:m])
        d = np.max(np.abs(ct.e_L[:m] - zoh.e_L[:m]), axis=1)
        print(f'paper.yaml {fig}, max |e_L continuous - e_L 1 kHz| [rad] over '
              + ', '.join(f'[0, {T:g}) s: {np.max(d[zoh.t[:m] < T]):.3g}'
                          for T in (0.05, 0.5, 3.0, 10.0)))
    print('  first held sample (test_reproduce): bound at 0.05 s '
          f'{first_sample_bound(paper[0], np.array(0.05)):.3g} rad')
    print('paper.yaml, continuous time, no torque limit, both actuators: time |e_L| passes '
          f'{STOP_RAD:g} rad by integrator')
    for method, rtol in (('Radau', 1e-6), ('Radau', 1e-9), ('LSODA', 1e-6), ('LSODA', 1e-9)):
        run = continuous_run('', *paper, torque_limit=False, method=method, rtol=rtol)
        print(f'  {method:6s} rtol {rtol:.0e}: {run.stopped_at:.6g} s  (wall {run.wall_s:.1f} s)')
    print('paper.yaml with one open choice changed, continuous time, no torque limit, both '
          f'actuators: time |e_L| passes {STOP_RAD:g} rad (run to {VARIANT_S:g} s at most)')
    for change in ({'alpha_per_s': 1.0}, {'alpha_per_s': 2.0}, {'alpha_per_s': 10.0},
                   {'alpha_per_s': 20.0}, {'smooth_norms': True}, {'gravity_convention': 'cos'}):
        pp, cp = load(str(cfg / 'paper.yaml'), **change)
        if 'gravity_convention' in change:      # the plant's gravity too: a model parameter
            pp, cp = with_model(pp, cp, **change)
        run = continuous_run('', {**pp, 'duration_s': VARIANT_S}, cp, torque_limit=False)
        print(f'  {change}: {run.stopped_at if run.stopped_at is not None else math.nan:.5g} s'
              f'  (wall {run.wall_s:.1f} s)')
    shared = []
    for label, base in (('tuned.yaml', tuned), ('baseline pd_gravity', baseline)):
        run = sampled_run(f'{label}, 1 kHz, K_bar_1 = 2 K_bar_2, both actuators', *unequal(*base))
        print_figures(run, {**figures_of(run, limit), **sharing_of(run)})
        shared.append(panels(run, spring=True, label=label))
    plot_fig23(shared, out / 'unequal_fig2.png', 'K_bar_1 = 2 K_bar_2, 1 kHz: '
               'torques tau_i = K_bar_i z_i (4.2) supplied to the link')
    print(f'figures in {out}/')
    return 0


if __name__ == '__main__':
    sys.exit(main())
