"""Throughput of the batch simulator (rlfj_sim.batch): plant steps per second of wall time.

    python benchmarks/batch_sim.py [--config config/tuned.yaml] [--candidates N] [--plants 1]
                                   [--duration 10] [--fault]

One plant step is one sample of one run: the law (3.1)-(3.17) evaluated once and the plant
(2.1)-(2.3) advanced one period (RK4, ``substeps`` per period), so a batch of C candidates x P
plants over N samples is C P N steps. Candidates are the config's gains scaled by seeded factors
in [0.7, 1.3], plants seeded draws from the +/-``uncertainty`` box; the figures of every run are
accumulated as in tuning. Prints the conditions (batch size, law, derivative_mode, cores, load
average before and after) with the result; the issue 4 target is 1e6 steps/s for the 1-link
model on this 2-core machine. ``--workers`` (default: one per core) splits the candidates over
processes; the CPU time printed is that of this process and its workers.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rlfj_control.core.bounds import Box  # noqa: E402
from rlfj_control.core.config import node_params  # noqa: E402
from rlfj_sim.batch import GAIN_COLUMNS, gain_row, sample_plants, simulate_batch  # noqa: E402
from rlfj_sim.offline import paper_failure  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--config', type=Path, default=ROOT / 'config' / 'tuned.yaml')
    ap.add_argument('--candidates', type=int, default=None,
                    help='candidates (default: 1000 per worker, the batch that runs fastest '
                         'per process here)')
    ap.add_argument('--plants', type=int, default=1)
    ap.add_argument('--duration', type=float, default=10.0, help='simulated time [s]')
    ap.add_argument('--fault', action='store_true', help='fail actuator 2 at 3 s')
    ap.add_argument('--workers', type=int, default=os.cpu_count() or 1,
                    help='processes the candidates are split over (default: one per core)')
    args = ap.parse_args(argv)
    if args.candidates is None:
        args.candidates = 1000 * args.workers
    pp = node_params(args.config, 'plant')
    cp = node_params(args.config, 'controller')
    pp['duration_s'] = args.duration
    rng = np.random.default_rng(0)
    rows = gain_row(cp) * rng.uniform(0.7, 1.3, size=(args.candidates, len(GAIN_COLUMNS)))
    scales = sample_plants(len(pp['joints']), args.plants, 1, Box.from_params(cp))
    faults = paper_failure(pp['joints']) if args.fault else []
    load0 = os.getloadavg()

    def cpu_s():            # this process and its finished workers [s]
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system
    w0, c0 = time.perf_counter(), cpu_s()
    figs = simulate_batch(pp, cp, rows, scales, faults, workers=args.workers)
    wall, cpu = time.perf_counter() - w0, cpu_s() - c0
    load1 = os.getloadavg()
    samples = int(round(args.duration / pp['dt_s'])) + 1
    steps = args.candidates * args.plants * samples
    print(f'config {args.config.name}: model {pp["model"]}, law {cp["law"]}, derivative_mode '
          f'{cp["derivative_mode"]}, dt {pp["dt_s"]:g} s, substeps {pp["substeps"]}')
    print(f'batch {args.candidates} candidates x {args.plants} plants = '
          f'{args.candidates * args.plants} runs x {samples} samples ({args.duration:g} s)'
          f'{", actuator 2 fails at 3 s" if args.fault else ""}')
    print(f'cores {os.cpu_count()}, {args.workers} worker process(es) (numpy single-threaded '
          'in each), load average before '
          f'{load0[0]:.2f} / after {load1[0]:.2f} (1 min)')
    print(f'wall {wall:.2f} s, cpu {cpu:.2f} s: {steps / wall:.3g} plant steps/s of wall time '
          f'({steps / cpu:.3g} per cpu second); finite runs {int(np.sum(figs["finite"]))}'
          f'/{figs["finite"].size}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
