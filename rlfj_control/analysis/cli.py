"""``analyze BAG`` and ``compare BAG BAG ...``: metrics tables, Fig. 2/3 figures, the guarantee.

Python API (what the commands and the tests call): :func:`analyze` and :func:`compare` return
their results and write the files; :func:`analyze_main` / :func:`compare_main` are the
entry points. Bad input (not a bag, an empty or corrupt bag, a missing topic, a bag of
another robot, a params file that does not match) gives one line on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from rlfj_control.bag.reader import BagError
from rlfj_control.core.metrics import SETTLE_S
from rlfj_control.core.params import ParameterError

from .figures import Run, jsonable, write_fig23
from .guarantee_check import GuaranteeReport, check_guarantee, write_guarantee
from .recording import Params, Recording, load_params, load_recording, torque_limit

EXIT_BAD_INPUT = 2


@dataclass
class Analysis:
    """One bag's results: metrics (name -> value) and the files written."""

    recording: Recording
    metrics: dict[str, float]
    guarantee: GuaranteeReport | None
    files: list[Path] = field(default_factory=list)


def _run(rec: Recording) -> Run:
    """The Fig. 2/3 series of a recording (applied torques in panels c, d)."""
    return Run(rec.label, rec.t, rec.e_L, rec.de_L, rec.tau[:, 0], rec.tau[:, 1],
               rec.fault_time, t_tau=rec.t_tau, joints=rec.joints)


def _format_value(v: float) -> str:
    if isinstance(v, float) and math.isnan(v):
        return 'n/a'
    if isinstance(v, float) and math.isinf(v):
        return 'not recovered'
    return f'{v:.6g}'


def format_table(columns: Sequence[tuple[str, dict[str, float]]]) -> str:
    """Metrics side by side: one row per metric, one column per (label, metrics)."""
    names = list(dict.fromkeys(k for _, m in columns for k in m))
    width = max(len(k) for k in names) + 2
    cols = [max(14, len(label) + 2) for label, _ in columns]
    lines = [' ' * width + ''.join(f'{label:>{w}}' for (label, _), w in zip(columns, cols))]
    for k in names:
        lines.append(f'{k:<{width}}' + ''.join(
            f'{_format_value(m.get(k, math.nan)):>{w}}' for (_, m), w in zip(columns, cols)))
    return '\n'.join(lines)


def analyze(bag: str | Path, params_file: str | Path | None = None,
            out: str | Path | None = None, fault_time: float | None = None,
            limit: Sequence[float] | None = None, guarantee: bool = True) -> Analysis:
    """Metrics, Fig. 2/3 (PNG + JSON), metrics.json and, with a params file, the guarantee
    (PNG + JSON) of one bag, written to ``out`` (default: ``<bag>_analysis`` beside it)."""
    params = load_params(params_file) if params_file else None
    rec = load_recording(bag, params, fault_time)
    metrics = rec.metrics(torque_limit(params, limit))
    out = Path(out) if out else rec.path.with_name(rec.path.name + '_analysis')
    files = list(write_fig23([_run(rec)], out / 'fig23.png', title=f'{rec.label}'))
    report = check_guarantee(rec, params) if (params and guarantee) else None
    if report is not None:
        files += write_guarantee(report, out / 'guarantee.png', title=rec.label)
    (out / 'metrics.json').write_text(json.dumps(jsonable(metrics), indent=1))
    files.append(out / 'metrics.json')
    return Analysis(rec, metrics, report, files)


def compare(bags: Sequence[str | Path], params_files: Sequence[str | Path] = (),
            out: str | Path = 'compare', fault_time: float | None = None,
            limit: Sequence[float] | None = None) -> tuple[list[Analysis], list[Path]]:
    """Metrics of every bag side by side and their Fig. 2/3 overlaid, written to ``out``.

    ``params_files``: none, one for every bag, or one per bag (same order).
    """
    if len(params_files) not in (0, 1, len(bags)):
        raise ParameterError(f'{len(params_files)} params files for {len(bags)} bags: give '
                             'none, one for all, or one per bag')
    plist = [load_params(p) for p in params_files]
    params: list[Params | None] = (plist * len(bags) if len(plist) == 1 else plist) or \
        [None] * len(bags)
    recs, labels = [], []
    for bag, p in zip(bags, params):
        rec = load_recording(bag, p, fault_time)
        label = rec.label if rec.label not in labels else str(rec.path)
        rec.label = label
        labels.append(label)
        recs.append(rec)
    results = [Analysis(r, r.metrics(torque_limit(p, limit)), None) for r, p in zip(recs, params)]
    out = Path(out)
    files = list(write_fig23([_run(r) for r in recs], out / 'fig23.png',
                             title=' vs '.join(labels)))
    (out / 'metrics.json').write_text(json.dumps(
        jsonable({a.recording.label: a.metrics for a in results}), indent=1))
    files.append(out / 'metrics.json')
    return results, files


def _common_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument('--fault-time', type=float, metavar='S',
                    help='fault time [s] for a bag without /fault_events (a robot)')
    ap.add_argument('--torque-limit', type=float, nargs=2, metavar=('L1', 'L2'),
                    help='torque limits of actuators 1, 2 [N m] (default: the params file\'s '
                         'plant section)')


def _fail(prog: str, exc: Exception) -> int:
    print(f'{prog}: {" ".join(str(exc).split())}', file=sys.stderr)
    return EXIT_BAD_INPUT


def analyze_main(argv: Sequence[str] | None = None) -> int:
    """Entry point ``analyze``."""
    ap = argparse.ArgumentParser(
        prog='analyze', description='Metrics, Fig. 2/3 figures and the guarantee check of '
        f'one recorded run. Windows: start-up [0, {SETTLE_S:g}) s, before the fault '
        f'[{SETTLE_S:g} s, fault), after it; recovery: from the fault until |e_L| is back under '
        f'twice its maximum over [{SETTLE_S:g} s, fault) and stays there.')
    ap.add_argument('bag', help='rosbag2 bag folder (MCAP or sqlite3)')
    ap.add_argument('--params-file', help='the ROS 2 params YAML the run used (config/*.yaml): '
                    'bounds and gains for the guarantee, the plant for (3.18), the torque limit')
    ap.add_argument('--out', help='folder for the figures and JSON (default: <bag>_analysis)')
    ap.add_argument('--no-guarantee', action='store_true', help='skip the guarantee check')
    _common_args(ap)
    args = ap.parse_args(argv)
    try:
        res = analyze(args.bag, args.params_file, args.out, args.fault_time, args.torque_limit,
                      not args.no_guarantee)
    except (BagError, ParameterError, OSError, ValueError) as exc:
        return _fail('analyze', exc)
    rec = res.recording
    print(f'{rec.path}: {len(rec.t)} samples, {rec.t[-1] - rec.t[0]:.4g} s, joints '
          f'{", ".join(rec.joints)}; e_L from {rec.e_L_source}')
    print(format_table([(rec.label, res.metrics)]))
    if res.guarantee is not None:
        print('guarantee (Theorem 3.1, Lemma A.1, Remark 3.3):')
        print(res.guarantee.table())
    elif args.params_file is None and not args.no_guarantee:
        print('guarantee: not checked (give --params-file: the bag does not store the '
              "controller's bounds and gains)")
    for f in res.files:
        print(f'wrote {f}')
    return 0


def compare_main(argv: Sequence[str] | None = None) -> int:
    """Entry point ``compare``."""
    ap = argparse.ArgumentParser(prog='compare', description='The analyze metrics of several '
                                 'recorded runs side by side, with Fig. 2/3 overlaid.')
    ap.add_argument('bags', nargs='+', help='rosbag2 bag folders')
    ap.add_argument('--params-file', action='append', default=[],
                    help='params YAML: once for all bags, or once per bag in order')
    ap.add_argument('--out', default='compare', help='folder for the figure and JSON '
                    '(default: ./compare)')
    _common_args(ap)
    args = ap.parse_args(argv)
    if len(args.bags) < 2:
        ap.error('give at least two bags')
    try:
        results, files = compare(args.bags, args.params_file, args.out, args.fault_time,
                                 args.torque_limit)
    except (BagError, ParameterError, OSError, ValueError) as exc:
        return _fail('compare', exc)
    print(format_table([(a.recording.label, a.metrics) for a in results]))
    for f in files:
        print(f'wrote {f}')
    return 0


if __name__ == '__main__':   # python -m rlfj_control.analysis.cli {analyze,compare} ...
    COMMANDS = {'analyze': analyze_main, 'compare': compare_main}
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        print('usage: python -m rlfj_control.analysis.cli {analyze,compare} ...', file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)
    sys.exit(COMMANDS[sys.argv[1]](sys.argv[2:]))
