"""The bounds' verdicts over the plants of the box: which plants, computed over processes, counted.

rlfj_sim.startup_bound and rlfj_sim.failure_bound each answer one question of one plant (a
:class:`~rlfj_sim.startup_bound.StartVerdict`: a lower bound on the peak torque of any input,
an input that does it, against the plant's limit). This module holds what they share: the
plants (the nominal one, check_issue3's seeded random plants and the corners of the box), the
command-line arguments that choose them, the verdicts of many plants over worker processes,
and one way of counting and printing them, which check_issue3 --bound uses as well.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Callable, Iterator, Mapping, Sequence


def box_plants(pp: Mapping, cp: Mapping, count: int, seed: int, corners: bool) -> list:
    """[(name, params, scale)]: the nominal plant, check_issue3's ``count`` plants drawn with
    ``seed`` and (``corners``) the corners of the controller's box."""
    from rlfj_control.core.bounds import Box
    from rlfj_sim.check_issue3 import corner_plants, random_plants
    box = Box.from_params(cp)
    return [('nominal', pp, None)] + random_plants(pp, count, seed, box) \
        + (corner_plants(pp, box) if corners else [])


def add_plant_arguments(ap: argparse.ArgumentParser) -> None:
    """--config, --plants, --seed, --no-corners, --only, --workers: the plants of
    :func:`chosen_plants` and the processes of :func:`plant_verdicts`."""
    from rlfj_sim.check_issue3 import RANDOM_PLANTS, ROBUST_CONFIG, SEED
    ap.add_argument('--config', type=Path, default=ROBUST_CONFIG,
                    help='parameters YAML: the plant, and the box of its controller '
                         '(default config/robust.yaml)')
    ap.add_argument('--plants', type=int, default=RANDOM_PLANTS,
                    help='random plants (check_issue3\'s)')
    ap.add_argument('--seed', type=int, default=SEED)
    ap.add_argument('--no-corners', action='store_true')
    ap.add_argument('--only', default='', metavar='NAME,...',
                    help="only these plants (check_issue3's names: nominal, random#07, "
                         "corner+++-+--+)")
    ap.add_argument('--workers', type=int, default=2, help='processes')


def chosen_plants(args: argparse.Namespace, prog: str) -> tuple[dict, dict, list] | None:
    """(plant params, controller params, plants) that the arguments of
    :func:`add_plant_arguments` choose; None, with the reason on stderr, for an unknown name."""
    from rlfj_sim.check_issue3 import load
    pp, cp = load(args.config)
    plants = box_plants(pp, cp, args.plants, args.seed, not args.no_corners)
    if args.only:
        names = args.only.split(',')
        unknown = sorted(set(names) - {name for name, _, _ in plants})
        if unknown:
            print(f'{prog}: no plant named {", ".join(unknown)} (names: nominal, '
                  f'random#00.., corner + 8 signs)', file=sys.stderr)
            return None
        plants = [p for p in plants if p[0] in names]
    return pp, cp, plants


def plant_verdicts(verdict: Callable, plants: Sequence, workers: int = 1) -> Iterator:
    """``verdict(params)`` of every plant of ``plants`` [(name, params, scale)], in their order,
    each as soon as it is known (a generator), over ``workers`` processes
    (:func:`rlfj_sim.pool.ordered_map`)."""
    from rlfj_sim.pool import ordered_map
    return ordered_map(verdict, [p for _, p, _ in plants], workers)


def verdict_counts(plants: Sequence, verdicts: Sequence) -> tuple[str, list, float]:
    """('F shown feasible (an input found), K shown impossible (names), U undecided', the names
    shown impossible, the smallest limit) of ``verdicts`` on ``plants``."""
    impossible = [name for (name, _, _), v in zip(plants, verdicts) if v.impossible]
    feasible = sum(v.feasible for v in verdicts)
    return (f'{feasible} shown feasible (an input found), {len(impossible)} shown impossible '
            f'({", ".join(impossible) or "none"}), '
            f'{len(plants) - len(impossible) - feasible} undecided',
            impossible, min(v.limit for v in verdicts))


def counted_verdicts(verdict: Callable, plants: Sequence, workers: int = 1
                     ) -> tuple[str, list, float]:
    """:func:`verdict_counts` of ``verdict`` on every plant of ``plants``
    (:func:`plant_verdicts`)."""
    return verdict_counts(plants, list(plant_verdicts(verdict, plants, workers)))


def print_verdicts(verdict: Callable, plants: Sequence, workers: int, prog: str) -> list | None:
    """Print each plant's :func:`~rlfj_sim.startup_bound.verdict_line` as it comes, then
    :func:`verdict_counts` with the wall time taken and the largest lower bound; the verdicts,
    or None (the reason on stderr) for a plant the bound does not cover."""
    from rlfj_sim.startup_bound import verdict_line
    t0 = time.perf_counter()
    verdicts = []
    try:
        for (name, _, _), v in zip(plants, plant_verdicts(verdict, plants, workers)):
            verdicts.append(v)
            print(verdict_line(name, v), flush=True)
    except ValueError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return None
    counts, _, limit = verdict_counts(plants, verdicts)
    top = max(range(len(plants)), key=lambda i: verdicts[i].low)
    print(f'{len(plants)} plants ({time.perf_counter() - t0:.0f} s, {workers} processes), within '
          f'+/-{limit:g} N m: {counts}; largest lower bound {verdicts[top].low:.2f} N m '
          f'({plants[top][0]})')
    return verdicts
