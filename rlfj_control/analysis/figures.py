"""Figures laid out as the paper's Fig. 2 / Fig. 3, as PNG (matplotlib Agg) and as JSON.

Four panels, top to bottom as in the paper: (a) link position error e_L [rad], (b) link
velocity error de_L [rad/s], (c) torque of actuator 1 [N m], (d) torque of actuator 2 [N m],
against time [s], with the actuator failure marked by a dashed vertical line. One
:class:`Run` per curve set: several runs overlay (``compare``); a run of several joints draws
one line per joint.

Used by ``analyze`` / ``compare`` (from bags) and by anyone holding arrays, e.g.::

    from rlfj_control.analysis.figures import Run, write_fig23
    write_fig23([Run('tuned', t, e_L, de_L, tau_1, tau_2, fault_time=3.0)], 'fig3.png')

which writes ``fig3.png`` and ``fig3.json`` (the same series, for scripts).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

PANELS = (
    ('e_L', 'link position error e_L [rad]'),
    ('de_L', 'link velocity error de_L [rad/s]'),
    ('tau_1', 'torque of actuator 1 [N m]'),
    ('tau_2', 'torque of actuator 2 [N m]'),
)


@dataclass
class Run:
    """One run's series: times t [s] (N,) and each panel's values (N,) or (N, n joints).

    ``tau_1``, ``tau_2`` may be sampled at other times than e_L: give them ``t_tau``.
    ``joints`` names the columns (default joint1..n); ``fault_time`` [s] or None.
    """

    label: str
    t: np.ndarray
    e_L: np.ndarray
    de_L: np.ndarray
    tau_1: np.ndarray
    tau_2: np.ndarray
    fault_time: float | None = None
    t_tau: np.ndarray | None = None
    joints: Sequence[str] = field(default=())

    def series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times (N,), values (N, n)) of one panel."""
        values = np.asarray(getattr(self, name), dtype=float)
        values = values.reshape(len(values), -1)
        t = self.t if name in ('e_L', 'de_L') or self.t_tau is None else self.t_tau
        t = np.asarray(t, dtype=float)
        if t.shape != (values.shape[0],):
            raise ValueError(f'run {self.label!r}: {name} has {values.shape[0]} samples '
                             f'for {t.size} times')
        return t, values

    def joint_names(self, n: int) -> list[str]:
        """Column names: ``joints`` if given, else joint1..n."""
        if len(self.joints) == n:
            return list(self.joints)
        return [f'joint{j + 1}' for j in range(n)]


def _finite_or_none(values: np.ndarray) -> list:
    """Floats for JSON: nan and inf become null."""
    return [float(v) if math.isfinite(v) else None for v in values]


def jsonable(obj):
    """``obj`` with numpy arrays and numbers as lists and floats, nan / inf as null (JSON has
    neither), for json.dumps."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def fig23_data(runs: Sequence[Run], title: str = '') -> dict:
    """The figure as a JSON-ready dict: panels, and per run its fault time and series.

    ``{"title", "panels": [[key, axis label], ...], "runs": [{"label", "fault_time_s",
    "series": {key: {"t_s": [...], "joints": {name: [...]}}}}]}``; nan is null.
    """
    out = {'title': title, 'panels': [list(p) for p in PANELS], 'runs': []}
    for run in runs:
        series = {}
        for key, _ in PANELS:
            t, values = run.series(key)
            names = run.joint_names(values.shape[1])
            series[key] = {'t_s': _finite_or_none(t),
                           'joints': {nm: _finite_or_none(values[:, j])
                                      for j, nm in enumerate(names)}}
        out['runs'].append({'label': run.label,
                            'fault_time_s': None if run.fault_time is None
                            else float(run.fault_time),
                            'series': series})
    return out


def plot_fig23(runs: Sequence[Run], png: str | Path, title: str = '') -> Path:
    """Draw the four panels of Fig. 2/3 for ``runs`` (overlaid) into the PNG ``png``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    png = Path(png)
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(8.0, 9.0))
    colours = plt.rcParams['axes.prop_cycle'].by_key()['color']
    faults_drawn: set[float] = set()
    for r, run in enumerate(runs):
        colour = colours[r % len(colours)]
        for ax, (key, ylabel) in zip(axes, PANELS):
            t, values = run.series(key)
            names = run.joint_names(values.shape[1])
            for j in range(values.shape[1]):
                label = run.label if values.shape[1] == 1 else f'{run.label} {names[j]}'
                ax.plot(t, values[:, j], color=colour, lw=0.9,
                        ls=('-', '--', ':', '-.')[j % 4], label=label)
            ax.set_ylabel(ylabel, fontsize=8)
            ax.grid(True, lw=0.3)
        if run.fault_time is not None and run.fault_time not in faults_drawn:
            faults_drawn.add(run.fault_time)
            for ax in axes:
                ax.axvline(run.fault_time, color='k' if len(runs) == 1 else colour, ls='--',
                           lw=0.8)
            axes[0].annotate(f'actuator failure, t = {run.fault_time:g} s',
                             (run.fault_time, 1.0), xycoords=('data', 'axes fraction'),
                             xytext=(3, -10), textcoords='offset points', fontsize=7)
    for ax, letter in zip(axes, 'abcd'):
        ax.set_title(f'({letter})', loc='left', fontsize=8)
    axes[-1].set_xlabel('time [s]')
    if len(runs) > 1 or any(np.asarray(run.e_L).ndim > 1 and np.shape(run.e_L)[1] > 1
                            for run in runs):
        axes[0].legend(fontsize=7, loc='upper right')
    return save_figure(fig, png, title)


def save_figure(fig, png: str | Path, title: str = '') -> Path:
    """Title, lay out, write ``fig`` to the PNG ``png`` (creating its folder), close it."""
    import matplotlib.pyplot as plt

    png = Path(png)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return png


def write_fig23(runs: Sequence[Run], png: str | Path, title: str = '') -> tuple[Path, Path]:
    """Write the PNG ``png`` and, beside it, the same figure's data as ``<png stem>.json``."""
    png = plot_fig23(runs, png, title)
    js = png.with_suffix('.json')
    js.write_text(json.dumps(fig23_data(runs, title)))
    return png, js
