"""Batch simulator: candidate gain sets x plants of the uncertainty box, in one vectorised run.

Not a second simulator: the plant (:class:`~rlfj_sim.plant.Plant`, (2.1)-(2.3)), the law
(:func:`~rlfj_control.core.law.make_law`, (3.1)-(3.17)) and the lockstep loop
(:func:`rlfj_sim.offline.lockstep`) are the single-run ones, given arrays: the uncertain model
parameters of P plants as (P, n), the gains and epsilons of C candidates as (C, 1) and
(C, 1, 2), so that numpy broadcasts them to the batch shape (C, P) and every operation of one
sample acts on all C x P runs at once. A single run is the batch of none, so each run of a batch
equals :func:`rlfj_sim.offline.simulate` of its own parameters (test/test_batch.py: to 0 rad).

It lives in rlfj_sim next to the offline simulator because it is that simulator (plant + law +
loop) run over arrays; the search that uses it is :mod:`rlfj_control.tuning.tune`.

The figures of each run are accumulated sample by sample (:class:`Figures`): a 10 s batch of
1000 runs would otherwise hold gigabytes of trace.
"""
from __future__ import annotations

import math
from typing import Callable, Mapping, Sequence

import numpy as np

from rlfj_control.core.law import Gains
from rlfj_control.core.bounds import Box
from rlfj_control.core.params import CONTROLLER_PARAMS, UNCERTAIN, ParameterError, check_value

from .offline import Trace, lockstep, setup
from .plant import FaultAction, Plant

#: Columns of a candidate row: the gains and epsilons of (3.2), (3.15), (3.17), actuator 1, 2.
GAIN_COLUMNS = ('alpha_per_s', 'k_L', 'k_eta[0]', 'k_eta[1]', 'k_pi[0]', 'k_pi[1]', 'eps_L',
                'eps_eta[0]', 'eps_eta[1]', 'eps_pi[0]', 'eps_pi[1]')
_SPECS = {s.name: s for s in CONTROLLER_PARAMS}


def gain_row(cp: Mapping) -> np.ndarray:
    """The candidate row (:data:`GAIN_COLUMNS`) of a controller parameter set."""
    return np.array([cp['alpha_per_s'], cp['k_L'], *cp['k_eta'], *cp['k_pi'], cp['eps_L'],
                     *cp['eps_eta'], *cp['eps_pi']], float)


def row_params(row: Sequence[float]) -> dict:
    """The controller parameters of one candidate row, checked against their ParamSpec."""
    r = [float(v) for v in row]
    values = {'alpha_per_s': r[0], 'k_L': r[1], 'k_eta': r[2:4], 'k_pi': r[4:6],
              'eps_L': r[6], 'eps_eta': r[7:9], 'eps_pi': r[9:11]}
    return {name: check_value(_SPECS[name], v) for name, v in values.items()}


def gains_of_rows(rows: np.ndarray) -> Gains:
    """Gains of C candidates (rows (C, 11)) shaped (C, 1), (C, 1, 2) for the batch (C, P)."""
    rows = np.asarray(rows, float)
    if rows.ndim != 2 or rows.shape[1] != len(GAIN_COLUMNS):
        raise ValueError(f'candidate gains: expected an array (C, {len(GAIN_COLUMNS)}) with '
                         f'columns {", ".join(GAIN_COLUMNS)}; got shape {rows.shape}')
    for row in rows:
        try:
            row_params(row)
        except ParameterError as exc:
            raise ValueError(f'candidate gains: {exc}') from None
    c = rows[:, None, :]                                                  # (C, 1, 11)
    return Gains(alpha=c[..., 0], k_L=c[..., 1], k_eta=c[..., 2:4], k_pi=c[..., 4:6],
                 eps_L=c[..., 6], eps_eta=c[..., 7:9], eps_pi=c[..., 9:11])


def draw_scales(n_joints: int, count: int, seed: int, box: Box) -> np.ndarray:
    """Scales (count, 8, n) of :data:`~rlfj_control.core.params.UNCERTAIN` (axis 1), each
    drawn uniformly and independently in [1 - u_k, 1 + u_k] of the box with
    ``numpy.random.default_rng(seed)``, in the order plant, parameter, joint (a parameter the
    box takes as known, u_k = 0, is drawn all the same and stays at 1, so the others do not
    depend on which are known). The one random stream of the project's plants:
    :func:`sample_plants` and ``rlfj_sim.check_issue3.random_plants`` take theirs from it."""
    u = np.asarray(box.u, float)
    if np.any(u < 0.0) or np.any(u >= 1.0):
        raise ValueError(f'plants: every relative bound must be in [0, 1), got {box.u}')
    rng = np.random.default_rng(seed)
    u = u[:, None]
    return rng.uniform(1.0 - u, 1.0 + u, size=(count, len(UNCERTAIN), n_joints))


def sample_plants(n_joints: int, count: int, seed: int, box: Box) -> np.ndarray:
    """Scales (count, 8, n) of :data:`~rlfj_control.core.params.UNCERTAIN` (axis 1): plant 0
    is nominal (all 1), the others are those of :func:`draw_scales`."""
    if count < 1:
        raise ValueError(f'plants: need at least 1, got {count}')
    scales = draw_scales(n_joints, count, seed, box)
    scales[0] = 1.0
    return scales


def plants_params(pp: Mapping, scales: np.ndarray) -> dict:
    """Plant parameters with each uncertain one an array (P, n): nominal x scale."""
    n = len(pp['joints'])
    scales = np.asarray(scales, float)
    if scales.ndim != 3 or scales.shape[1:] != (len(UNCERTAIN), n):
        raise ValueError(f'plant scales: expected an array (P, {len(UNCERTAIN)}, {n}) over '
                         f'{", ".join(UNCERTAIN)}; got shape {scales.shape}')
    if not np.all(np.isfinite(scales)) or np.any(scales <= 0.0):
        raise ValueError('plant scales: every scale must be finite and > 0')
    out = dict(pp)
    for i, name in enumerate(UNCERTAIN):
        out[name] = np.asarray(pp[name], float) * scales[:, i]
    return out


class Figures:
    """The figures of :func:`rlfj_sim.check_issue3.run_figures`, accumulated per sample over a
    batch (each an array of the batch shape): max |e_L| over [1, 10] s and [4, 10] s (inf for a
    run that is not finite), RMS u_m1 over [4, 10] s, total variation of each applied u_mi
    over [1, 10] s per second (/ 9 s), the largest applied |u_mi| over [1, 10] s, last time at
    the torque limit, and the number of samples at the limit from ``LIMIT_FROM_S`` on (issue 3:
    none after 0.5 s). Torques are the applied ones (clipped, zero while failed), as in
    run_figures."""

    LIMIT_FROM_S = 0.5
    TOL = 1e-9              # window edges, as run_figures

    def __init__(self, shape: tuple, torque_limit):
        self.lim = np.asarray(torque_limit, float)[:, None] * (1 - 1e-12)   # (2, 1)
        self.finite = np.ones(shape, bool)
        self.max_e_1_10 = np.zeros(shape)
        self.max_e_4_10 = np.zeros(shape)
        self.max_e = np.zeros(shape)
        self.tv = np.zeros(shape + (2,))
        self.max_u_1_10 = np.zeros(shape)
        self.sq_um1_4_10 = np.zeros(shape)
        self.count_4_10 = 0
        self.last_at_limit = np.full(shape, -math.inf)
        self.at_limit = np.zeros(shape, int)
        self._prev = None       # applied torque (..., 2, n) of the previous sample in [1, 10]

    def __call__(self, k: int, plant: Plant, out) -> None:
        """Observer of :func:`rlfj_sim.offline.lockstep`."""
        self.add(plant.t, plant.x, np.stack(plant.applied, axis=-2), np.stack(out.u_m, axis=-2),
                 out.e_L)

    def add(self, t: float, x, applied, cmd, e_L) -> None:
        """One sample: time [s], state (..., 6n), applied torque and command (..., 2, n),
        e_L (..., n)."""
        tol = self.TOL
        self.finite &= (np.all(np.isfinite(x), axis=-1)
                        & np.all(np.isfinite(cmd), axis=(-1, -2)))
        e = np.max(np.abs(e_L), axis=-1)
        np.fmax(self.max_e, e, out=self.max_e)
        in_1_10 = 1.0 - tol <= t <= 10.0 + tol
        if in_1_10:
            np.fmax(self.max_e_1_10, e, out=self.max_e_1_10)
            if self._prev is not None:
                self.tv += np.sum(np.abs(applied - self._prev), axis=-1)
            self._prev = applied
            np.fmax(self.max_u_1_10, np.max(np.abs(applied), axis=(-1, -2)), out=self.max_u_1_10)
        else:
            self._prev = None
        if 4.0 - tol <= t <= 10.0 + tol:
            np.fmax(self.max_e_4_10, e, out=self.max_e_4_10)
            self.sq_um1_4_10 += np.sum(applied[..., 0, :] ** 2, axis=-1)
            self.count_4_10 += applied.shape[-1]
        at = np.any(np.abs(applied) >= self.lim, axis=(-1, -2))
        self.last_at_limit[at] = t
        if t >= self.LIMIT_FROM_S:
            self.at_limit += at

    def result(self) -> dict[str, np.ndarray]:
        bad = ~self.finite
        inf = math.inf

        def finite_or_inf(a):
            return np.where(bad, inf, a)
        rms = np.sqrt(self.sq_um1_4_10 / self.count_4_10) if self.count_4_10 else \
            np.full(self.finite.shape, math.nan)
        return {
            'finite': self.finite,
            'max_e_1_10': finite_or_inf(self.max_e_1_10),
            'max_e_4_10': finite_or_inf(self.max_e_4_10),
            'max_e': finite_or_inf(self.max_e),
            'rms_um1_4_10': rms,
            'tv_um1_per_s': self.tv[..., 0] / 9.0,
            'tv_um2_per_s': self.tv[..., 1] / 9.0,
            'max_u_1_10': finite_or_inf(self.max_u_1_10),
            'last_at_limit_s': self.last_at_limit,
            'samples_at_limit_after_0.5s': self.at_limit,
        }


def figures_of_trace(trace: Trace, torque_limit) -> dict[str, np.ndarray]:
    """:class:`Figures` of a recorded run (an offline :class:`Trace`, or one built from a bag)."""
    figures = Figures(trace.x.shape[1:-1], torque_limit)
    for k in range(len(trace.t)):
        figures.add(trace.t[k], trace.x[k], trace.applied[k], trace.command[k], trace.e_L[k])
    return figures.result()


def simulate_batch(pp: Mapping, cp: Mapping, rows: np.ndarray, scales: np.ndarray,
                   faults: Sequence[FaultAction] = (),
                   on_sample: Callable[[int], None] | None = None,
                   workers: int = 1) -> dict[str, np.ndarray]:
    """Figures (:class:`Figures`, each (C, P)) of C candidates (gain rows (C, 11),
    :data:`GAIN_COLUMNS`) on P plants (scales (P, 8, n) of :data:`UNCERTAIN` around the plant
    of ``pp``), all under the controller parameters ``cp`` otherwise, with ``faults``;
    ``on_sample(k)`` after each sample k (progress).

    ``workers`` > 1 splits the candidates (or, when there are fewer candidates than workers, the
    plants) over that many processes (numpy runs on one core each); the figures are those of
    one process, bit for bit, since no run's arithmetic depends on the other runs of its batch."""
    if workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    if cp['law'] != 'robust':
        raise ValueError(f"batch simulation tunes law 'robust'; the controller has law "
                         f"{cp['law']!r}")
    if workers > 1 and max(len(rows), len(scales)) > 1:
        return _simulate_split(pp, cp, rows, scales, faults, on_sample, workers)
    if cp['identify_link_length'] and len(rows) * len(scales) > 1:
        return _split_by_length(pp, cp, rows, scales, faults, on_sample)
    return _run_batch(pp, cp, rows, scales, faults, on_sample)


def _run_batch(pp, cp, rows, scales, faults, on_sample) -> dict[str, np.ndarray]:
    """The batch of :func:`simulate_batch` in this process, one law for all its runs."""
    gains = gains_of_rows(rows)
    bp = plants_params(pp, scales)
    shape = (len(gains.alpha), len(scales))
    plant, law, steps = setup(bp, cp, faults, gains, shape)
    figures = Figures(shape, pp['torque_limit_Nm'])

    def observe(k, plant, out):
        figures(k, plant, out)
        if on_sample is not None:
            on_sample(k)
    with np.errstate(all='ignore'):          # a diverging candidate must not stop the others
        lockstep(plant, law, steps, observe)
    return figures.result()


def first_fall(pp: Mapping, cp: Mapping, faults: Sequence[FaultAction] = ()):
    """The law of one run after its first two samples: with identify_link_length it has then
    measured the link length from the fall and, where its plans cover it, rebuilt itself
    (``measured_length_m``, ``identified_length_m``; core/length_id.py)."""
    plant, law, _ = setup(dict(pp, duration_s=pp['dt_s']), cp, faults)
    lockstep(plant, law, 1, lambda *a: None)
    return law


def _split_by_length(pp, cp, rows, scales, faults, on_sample) -> dict[str, np.ndarray]:
    """:func:`simulate_batch` of a config with identify_link_length. A law rebuilds its model
    on the link length measured in its runs (core/length_id.py), so it can serve only runs
    that measure the same length: one plant under any gains, and at times other plants of that
    link length (length_id.LENGTH_DECIMALS). The first two samples of each run
    (:func:`first_fall`) show the length its law rebuilds on, if any. Runs whose law does not
    rebuild are, sample for sample, runs of the config without the measurement, and go in one
    batch of that config; the others in one batch per length measured. A batch is a grid
    (candidates x plants): the candidates that found the same plants for a length share one
    (the tuner: every candidate on one plant, and all on the plants whose law does not
    rebuild). The figures are those of single runs (test/test_length_id.py); ``on_sample`` is
    called once for each sample index, in proportion to the runs done."""
    rows, scales = np.asarray(rows, float), np.asarray(scales, float)
    bp = plants_params(pp, scales)                        # (P, n) per parameter, checked
    steps = int(round(pp['duration_s'] / pp['dt_s'])) + 1
    total = len(rows) * len(scales)
    plants = [dict(pp, **{name: [float(v) for v in bp[name][p]] for name in UNCERTAIN})
              for p in range(len(scales))]
    groups: dict[tuple, list] = {}    # (length rebuilt on or None, plants) -> candidates
    for c, row in enumerate(rows):
        by_length: dict[float | None, list] = {}
        ccp = dict(cp, **row_params(row))
        for p, plant in enumerate(plants):
            length = first_fall(plant, ccp, faults).identified_length_m
            by_length.setdefault(length, []).append(p)
        for length, ps in by_length.items():
            groups.setdefault((length, tuple(ps)), []).append(c)
    out: dict[str, np.ndarray] = {}
    done = reported = 0

    def progress(k, runs):          # sample k of a group of ``runs`` runs after ``done`` runs
        nonlocal reported
        if on_sample is not None:
            upto = (done * steps + (k + 1) * runs) // total
            for j in range(reported, upto):
                on_sample(j)
            reported = max(reported, upto)
    for (length, ps), cs in groups.items():
        runs, ps = len(cs) * len(ps), list(ps)
        part = _run_batch(pp, dict(cp, identify_link_length=length is not None), rows[cs],
                          scales[ps], faults, lambda k, w=runs: progress(k, w))
        for key, v in part.items():
            out.setdefault(key, np.empty((len(rows), len(scales)), v.dtype))[np.ix_(cs, ps)] = v
        done += runs
    return out


_PROGRESS = None        # per-worker count of finished samples (shared memory, set in workers)


def _worker_init(progress) -> None:
    global _PROGRESS
    _PROGRESS = progress


def _worker_run(i: int, pp, cp, rows, scales, faults) -> dict[str, np.ndarray]:
    def done(k):
        _PROGRESS[i] = k + 1
    return simulate_batch(pp, cp, rows, scales, faults, done)


def _simulate_split(pp, cp, rows, scales, faults, on_sample, workers) -> dict[str, np.ndarray]:
    """:func:`simulate_batch` with the candidate rows (axis 0), or the plants (axis 1) when
    there are fewer rows than workers, split over ``workers`` processes."""
    import multiprocessing as mp
    import time

    from rlfj_sim.pool import default_signals
    rows, scales = np.asarray(rows, float), np.asarray(scales, float)
    axis = 0 if len(rows) >= workers else 1
    chunks = np.array_split(rows if axis == 0 else scales,
                            min(workers, len(rows) if axis == 0 else len(scales)))
    ctx = mp.get_context('fork')
    progress = ctx.Array('q', len(chunks), lock=False)
    reported = 0
    with ctx.Pool(len(chunks), initializer=default_signals,
                  initargs=(_worker_init, progress)) as pool:
        jobs = [pool.apply_async(_worker_run, (i, pp, cp, *((chunk, scales) if axis == 0
                                                            else (rows, chunk)), list(faults)))
                for i, chunk in enumerate(chunks)]
        while not all(j.ready() for j in jobs):
            time.sleep(0.2)
            if on_sample is not None:
                finished = min(progress)          # read once: the workers move on meanwhile
                for k in range(reported, finished):
                    on_sample(k)
                reported = max(reported, finished)
        parts = [j.get() for j in jobs]
        pool.close()        # the workers exit on their own: the with block's terminate()
        pool.join()         # could kill one holding the task queue's lock (the others hang)
    if on_sample is not None:
        for k in range(reported, min(progress)):
            on_sample(k)
    return {key: np.concatenate([part[key] for part in parts], axis=axis) for key in parts[0]}
