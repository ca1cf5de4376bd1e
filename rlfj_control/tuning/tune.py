"""Tune the gains and epsilons of the robust law with the batch simulator, worst case over plants.

    tune --params-file config/tuned.yaml [--out DIR] [--candidates 64] [--rounds 3]
         [--plants 8] [--seed 0] [--span 3] [--quick] [--no-ros]

Search (seeded random search with a shrinking box): the 11 gains and epsilons of (3.2), (3.15),
(3.17) (``rlfj_sim.batch.GAIN_COLUMNS``: alpha, k_L, k_eta_i, k_pi_i, eps_L, eps_eta_i, eps_pi_i).
The ParamSpecs of core/params.py bound each of them only below (> 0, no maximum), so each is
drawn log-uniformly in [c / s, c s] around the current centre c, s = ``span`` ** (2^-r) in
round r, and checked against its ParamSpec; round 0 is centred on the params file (its own
gains are candidate 0), each later round on the best candidate so far.

Score of a candidate (lower is better), worst case over the plants (plant 0 the nominal one
of the params file, the others drawn uniformly in the +/-``uncertainty`` box, seeded), with the
figures of issue 3 (rlfj_sim.check_issue3.run_figures, accumulated by rlfj_sim.batch.Figures):

    score = max(e_both / 1e-3, e_fail / 5e-3, tv / 100) + n_limit

e_both = max |e_L| over [1, 10] s with both actuators, e_fail = max |e_L| over [4, 10] s with
actuator 2 failing at 3 s, tv = total variation of each applied u_mi over [1, 10] s per second
[N m/s] (both runs), n_limit = samples at the torque limit after 0.5 s (both runs): the issue 3
acceptance figures of the paper's setting, each divided by its threshold, so score <= 1 means
every figure passes on every plant. Non-finite runs score inf.

Writes DIR/params.yaml (the params file with the best gains in its controller section, loaded
unchanged by ``controller --ros-args --params-file``), DIR/tradeoff.png (worst tracking error
against worst torque variation, every candidate) and DIR/candidates.csv; then, unless
``--no-ros``, re-runs the best candidate on the nominal plant through the ROS lockstep loop
(``bringup``, both scenarios) and prints the offline and ROS figures side by side.
"""
from __future__ import annotations

import argparse
import copy
import math
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import yaml

from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params, read_params_file
from rlfj_control.core.params import ParameterError
from rlfj_sim.batch import (GAIN_COLUMNS, figures_of_trace, gain_row, row_params, sample_plants,
                            simulate_batch)
from rlfj_sim.offline import PAPER_FAILURE, Trace, paper_failure

REFERENCE = {'e_both': 1e-3, 'e_fail': 5e-3, 'tv': 100.0}    # issue 3 thresholds
QUICK = dict(candidates=4, rounds=1, plants=2)


@dataclass
class Scores:
    """Per candidate (arrays (C,)), each the worst case over the plants."""

    e_both: np.ndarray      # max |e_L| [1, 10] s, both actuators [rad]
    e_fail: np.ndarray      # max |e_L| [4, 10] s, actuator 2 failing at 3 s [rad]
    tv: np.ndarray          # total variation of u_m1, u_m2 per second, both runs [N m/s]
    n_limit: np.ndarray     # samples at the torque limit after 0.5 s, both runs
    score: np.ndarray

    def row(self, c: int) -> dict[str, float]:
        return {k: float(getattr(self, k)[c])
                for k in ('score', 'e_both', 'e_fail', 'tv', 'n_limit')}


def score_figures(both: Mapping, fail: Mapping) -> Scores:
    """Scores from the figures of the two scenarios (arrays (C, P), or (C,) for one plant):
    worst case over the last axis, then the score of the module docstring."""
    def worst(a):
        a = np.asarray(a, float)
        return np.max(a, axis=-1) if a.ndim > 1 else a
    e_both = worst(both['max_e_1_10'])
    e_fail = worst(fail['max_e_4_10'])
    tv = np.maximum.reduce([worst(f[k]) for f in (both, fail)
                            for k in ('tv_um1_per_s', 'tv_um2_per_s')])
    n_limit = np.maximum(worst(both['samples_at_limit_after_0.5s']),
                         worst(fail['samples_at_limit_after_0.5s']))
    score = np.maximum.reduce([e_both / REFERENCE['e_both'], e_fail / REFERENCE['e_fail'],
                               tv / REFERENCE['tv']]) + n_limit
    score = np.where(np.isfinite(score), score, math.inf)
    return Scores(e_both, e_fail, tv, n_limit, score)


def evaluate(pp: Mapping, cp: Mapping, rows: np.ndarray, scales: np.ndarray,
             progress=None, workers: int = 1) -> tuple[Scores, dict, dict]:
    """(scores, figures both, figures fail) of candidate rows on plants ``scales``."""
    both = simulate_batch(pp, cp, rows, scales, (), progress, workers)
    fail = simulate_batch(pp, cp, rows, scales, paper_failure(pp['joints']), progress,
                          workers)
    return score_figures(both, fail), both, fail


def draw(rng: np.random.Generator, centre: np.ndarray, span: float, count: int) -> np.ndarray:
    """``count`` rows log-uniform in [centre / span, centre * span], each checked against the
    ParamSpecs (the only rule they give is > 0, which a log-uniform draw keeps)."""
    rows = centre * np.exp(rng.uniform(-math.log(span), math.log(span),
                                       size=(count, centre.size)))
    for r in rows:
        row_params(r)
    return rows


@dataclass
class TuneResult:
    rows: np.ndarray            # every candidate (N, 11)
    rounds: np.ndarray          # round of each candidate (N,)
    scores: Scores              # of every candidate, worst case over the plants
    nominal: Scores             # of every candidate on plant 0 (the params file's plant)
    best: int
    scales: np.ndarray          # plants (P, 8, n)
    figures_nominal: dict       # offline figures of the best candidate on plant 0 (nominal)


def tune(pp: Mapping, cp: Mapping, candidates: int, rounds: int, plants: int, seed: int,
         span: float, show_progress: bool = True, workers: int = 1) -> TuneResult:
    """The search of the module docstring; all randomness from ``seed``."""
    if candidates < 1 or rounds < 1:
        raise ValueError(f'need at least 1 candidate and 1 round, got {candidates} and {rounds}')
    if not span > 1.0:
        raise ValueError(f'span must be > 1, got {span:g}')
    if cp['law'] != 'robust':
        raise ValueError(f"tune works on law 'robust', the params file has {cp['law']!r}")
    from tqdm import tqdm
    rng = np.random.default_rng(seed)
    scales = sample_plants(len(pp['joints']), plants, seed + 1, Box.from_params(cp))
    samples = int(round(pp['duration_s'] / pp['dt_s'])) + 1
    bar = tqdm(total=rounds * 2 * (samples // 100), unit='100 samples', mininterval=2.0,
               disable=not show_progress,
               desc=f'tune {candidates} x {plants} plants', file=sys.stderr)
    all_rows, all_rounds, results = [], [], []
    centre = gain_row(cp)
    best_score, best_row = math.inf, centre
    for r in range(rounds):
        rows = draw(rng, centre, span ** (0.5 ** r), candidates)
        if r == 0:
            rows[0] = centre
        else:
            rows[0] = best_row
        sc, both, fail = evaluate(pp, cp, rows, scales, lambda k: bar.update(1) if k % 100 == 99
                                  else None, workers)
        all_rows.append(rows)
        all_rounds.append(np.full(candidates, r))
        results.append((sc, both, fail))
        i = int(np.argmin(sc.score))
        if sc.score[i] < best_score:
            best_score, best_row = float(sc.score[i]), rows[i]
        centre = best_row
        bar.set_postfix(best=f'{best_score:.4g}')
    bar.close()
    fields = ('e_both', 'e_fail', 'tv', 'n_limit', 'score')
    scores = Scores(*(np.concatenate([getattr(s[0], f) for s in results]) for f in fields))
    nominal_scores = [score_figures({k: v[:, 0] for k, v in both.items()},
                                    {k: v[:, 0] for k, v in fail.items()})
                      for _, both, fail in results]
    nominal_all = Scores(*(np.concatenate([getattr(s, f) for s in nominal_scores])
                           for f in fields))
    rows = np.concatenate(all_rows)
    best = int(np.argmin(scores.score))
    r, c = divmod(best, candidates)
    nominal = {'both': {k: v[c, 0] for k, v in results[r][1].items()},
               'fail': {k: v[c, 0] for k, v in results[r][2].items()}}
    return TuneResult(rows, np.concatenate(all_rounds), scores, nominal_all, best, scales, nominal)


# --- output -----------------------------------------------------------------------------------
def write_params(source: Path, row: Sequence[float], out: Path, note: str) -> None:
    """The params file ``source`` with the gains of ``row`` in its controller section."""
    data = copy.deepcopy(read_params_file(source))
    section = data.setdefault('controller', {}).setdefault('ros__parameters', {})
    section.update(row_params(row))
    for name in row_params(row):     # one place for each value: not also in '/**'
        data.get('/**', {}).get('ros__parameters', {}).pop(name, None)
    out.write_text(f'# {note}\n' + yaml.safe_dump(data, sort_keys=False))


def plot_tradeoff(res: TuneResult, path: Path) -> None:
    """Tracking error (max of e_both, e_fail) against torque variation of every candidate:
    worst case over the plants (left, the score's figures) and on the nominal plant (right)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), layout='constrained')
    for ax, s, where in ((axes[0], res.scores, f'worst of {len(res.scales)} plants'),
                         (axes[1], res.nominal, 'nominal plant')):
        err = np.maximum(s.e_both, s.e_fail)
        ok = np.isfinite(err) & np.isfinite(s.tv) & (err > 0) & (s.tv > 0)
        sc = ax.scatter(s.tv[ok], err[ok], c=res.rounds[ok], cmap='viridis', s=14,
                        label='candidates (colour: round)')
        ax.scatter(s.tv[0], err[0], marker='s', facecolors='none', edgecolors='k', s=80,
                   label='params file')
        ax.scatter(s.tv[res.best], err[res.best], marker='*', color='r', s=160,
                   label='best score')
        ax.axvline(REFERENCE['tv'], color='grey', ls=':', lw=1)
        ax.set_xscale('log')
        ax.set_yscale('log')
        ax.set_xlabel('total variation of u_mi per second, max over i [N m/s]')
        ax.set_ylabel('max |e_L| ([1,10] s both, [4,10] s failed) [rad]')
        ax.set_title(f'{len(err)} candidates, {where}')
        ax.legend(loc='best', fontsize=8)
    fig.colorbar(sc, ax=axes, label='round')
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_csv(res: TuneResult, path: Path) -> None:
    s = res.scores
    cols = ['round', *GAIN_COLUMNS, 'score', 'e_both_rad', 'e_fail_rad', 'tv_Nm_per_s',
            'samples_at_limit']
    lines = [','.join(cols)]
    for i, row in enumerate(res.rows):
        lines.append(','.join([str(int(res.rounds[i])), *(f'{v:.10g}' for v in row),
                               *(f'{float(v):.10g}' for v in (s.score[i], s.e_both[i],
                                                              s.e_fail[i], s.tv[i],
                                                              s.n_limit[i]))]))
    path.write_text('\n'.join(lines) + '\n')


# --- the ROS lockstep re-run --------------------------------------------------------------------
def trace_of_bag(path: Path, joints: Sequence[str]) -> Trace:
    """A :class:`Trace` from a bag of bringup: states, applied torque (motor_states effort),
    commands and e_L, one row per sample."""
    from rlfj_control.bag.reader import read_bag
    bag = read_bag(path, require=('/joint_states', '/motor_states', '/motor_commands',
                                  '/controller_state'))
    js, ms = bag.joint_states, bag.motor_states
    col = [[ms.names.index(f'{j}_motor{i}') for j in joints] for i in (1, 2)]
    x = np.concatenate([js.position, js.velocity, ms.position[:, col[0]],
                        ms.velocity[:, col[0]], ms.position[:, col[1]],
                        ms.velocity[:, col[1]]], axis=1)
    applied = np.stack([ms.effort[:, col[0]], ms.effort[:, col[1]]], axis=1)
    mc, cs = bag.motor_commands, bag.controller_state
    k_mc, k_cs = _answering(mc.stamp, js.stamp, path), _answering(cs.stamp, js.stamp, path)
    command = np.stack([mc.u_m1[k_mc], mc.u_m2[k_mc]], axis=1)
    return Trace(list(joints), js.stamp, x, applied, command, cs.e_L[k_cs])


def _answering(stamps: np.ndarray, state_stamps: np.ndarray, path: Path) -> np.ndarray:
    """Index of the first message stamped with each state sample's stamp (a controller's
    watchdog may add a zero command with a stamp already answered)."""
    k = np.minimum(np.searchsorted(stamps, state_stamps, side='left'), len(stamps) - 1)
    if len(stamps) == 0 or not np.array_equal(stamps[k], state_stamps):
        raise ValueError(f'bag {path}: the controller did not answer every state sample')
    return k


def ros_rerun(params: Path, out: Path, pp: Mapping) -> dict:
    """Figures of the nominal plant through ``bringup`` (lockstep), both scenarios."""
    return {name: figures_of_trace(trace, pp['torque_limit_Nm'])
            for name, trace in ros_runs(params, out, pp).items()}


def ros_runs(params: Path, out: Path, pp: Mapping) -> dict[str, Trace]:
    """The traces of ``bringup`` (lockstep, the nominal plant of ``params``) with both
    actuators ('both') and with actuator 2 of every joint failing at 3 s ('fail'), bags and
    logs in ``out``."""
    exe = shutil.which('bringup')
    if exe is None:
        raise RuntimeError('bringup not found on PATH: source scripts/env.sh (or use --no-ros)')
    traces = {}
    for name, fail in (('both', 'none'), ('fail', PAPER_FAILURE)):
        bag = out / f'ros_{name}'
        log = out / f'ros_{name}.log'
        with open(log, 'w') as f:
            code = subprocess.run([exe, '--params-file', str(params), '--bag', str(bag),
                                   '--fail', fail], stdout=f, stderr=subprocess.STDOUT).returncode
        if code != 0:       # the log's end in the message: ``out`` may be a temporary folder
            tail = '\n  '.join(log.read_text(errors='replace').splitlines()[-20:])
            raise RuntimeError(f'bringup ({name}) exited with status {code}; the end of {log}:'
                               f'\n  {tail}')
        traces[name] = trace_of_bag(bag, pp['joints'])
    return traces


def side_by_side(offline: Mapping, ros: Mapping) -> str:
    so = score_figures(_scalar(offline['both']), _scalar(offline['fail'])).row(0)
    sr = score_figures(_scalar(ros['both']), _scalar(ros['fail'])).row(0)
    lines = [f'  {"nominal plant":24s} {"offline":>14s} {"ROS lockstep":>14s} {"difference":>11s}']
    for k in so:
        lines.append(f'  {k:24s} {so[k]:14.8g} {sr[k]:14.8g} {abs(so[k] - sr[k]):11.3g}')
    return '\n'.join(lines)


def _scalar(fig: Mapping) -> dict:
    return {k: np.atleast_1d(np.asarray(v, float)) for k, v in fig.items()}


# --- command line -----------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='tune', description=__doc__.splitlines()[0])
    ap.add_argument('--params-file', type=Path, required=True,
                    help='ROS 2 params file to start from (config/tuned.yaml)')
    ap.add_argument('--out', type=Path, default=None,
                    help='output folder to create (default tune_<UTC time>)')
    ap.add_argument('--candidates', type=int, default=64, help='candidates per round')
    ap.add_argument('--rounds', type=int, default=3)
    ap.add_argument('--plants', type=int, default=8,
                    help='plants per candidate: the nominal one and random ones in the box')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--span', type=float, default=3.0,
                    help='round 0 draws each gain in [c / span, c span]; the span shrinks '
                         'as its square root each round')
    ap.add_argument('--quick', action='store_true',
                    help=f'a small search ({QUICK["candidates"]} candidates, '
                         f'{QUICK["rounds"]} round, {QUICK["plants"]} plants) for tests')
    ap.add_argument('--duration', type=float, default=None,
                    help='simulated time of each run [s] (default: duration_s of the params '
                         'file; the figures need 10 s, a shorter run cuts their windows)')
    ap.add_argument('--no-ros', action='store_true', help='skip the ROS lockstep re-run')
    ap.add_argument('--no-progress', action='store_true')
    ap.add_argument('--workers', type=int, default=os.cpu_count() or 1,
                    help='processes the candidates are split over (default: one per core)')
    args = ap.parse_args(argv)
    if args.quick:
        args.candidates, args.rounds, args.plants = (QUICK['candidates'], QUICK['rounds'],
                                                     QUICK['plants'])
    out = args.out or Path(time.strftime('tune_%Y%m%dT%H%M%SZ', time.gmtime()))
    try:
        pp = node_params(args.params_file, 'plant')
        cp = node_params(args.params_file, 'controller')
        if args.duration is not None:
            if not args.duration > 3.0 + pp['dt_s']:
                raise ValueError(f'--duration must be > 3 s (the failure), got {args.duration:g}')
            pp['duration_s'] = args.duration
        if out.exists():
            raise ValueError(f'output folder {out} exists already; name a new one with --out')
        if args.plants < 1:
            raise ValueError(f'--plants must be >= 1, got {args.plants}')
        t0 = time.perf_counter()
        res = tune(pp, cp, args.candidates, args.rounds, args.plants, args.seed, args.span,
                   not args.no_progress, args.workers)
        wall = time.perf_counter() - t0
    except (ParameterError, ValueError) as exc:
        print(f'tune: {exc}', file=sys.stderr)
        return 2
    out.mkdir(parents=True)
    s, b = res.scores, res.best
    params = out / 'params.yaml'
    write_params(args.params_file, res.rows[b], params,
                 f'tune --params-file {args.params_file} --seed {args.seed}: best of '
                 f'{len(res.rows)} candidates, score {s.score[b]:.10g} (worst of {args.plants} '
                 f'plants)')
    plot_tradeoff(res, out / 'tradeoff.png')
    write_csv(res, out / 'candidates.csv')
    n_runs = len(res.rows) * args.plants * 2
    print(f'tune: {len(res.rows)} candidates x {args.plants} plants x 2 scenarios = {n_runs} '
          f'runs of {pp["duration_s"]:g} s in {wall:.1f} s')
    print(f'params file: score {s.score[0]:.10g} (e_both {s.e_both[0]:.4g} rad, e_fail '
          f'{s.e_fail[0]:.4g} rad, tv {s.tv[0]:.4g} N m/s, at limit {int(s.n_limit[0])})')
    print(f'best:        score {s.score[b]:.10g} (e_both {s.e_both[b]:.4g} rad, e_fail '
          f'{s.e_fail[b]:.4g} rad, tv {s.tv[b]:.4g} N m/s, at limit {int(s.n_limit[b])})')
    nb = res.nominal
    print(f'best on the nominal plant: score {nb.score[b]:.10g} (e_both {nb.e_both[b]:.4g} rad, '
          f'e_fail {nb.e_fail[b]:.4g} rad, tv {nb.tv[b]:.4g} N m/s, at limit {int(nb.n_limit[b])})')
    print('best gains: ' + ', '.join(f'{k} {v:.6g}' for k, v in zip(GAIN_COLUMNS, res.rows[b])))
    print(f'wrote {params}, {out / "tradeoff.png"}, {out / "candidates.csv"}')
    if args.no_ros:
        return 0
    print('re-running the best candidate through the ROS lockstep loop (bringup, 2 runs) ...',
          flush=True)
    try:
        ros = ros_rerun(params, out, pp)
    except Exception as exc:      # the tuning result stands; say why the re-run did not
        print(f'tune: ROS re-run failed: {" ".join(str(exc).split())}', file=sys.stderr)
        return 1
    print(side_by_side(res.figures_nominal, ros))
    return 0


if __name__ == '__main__':
    sys.exit(main())
