"""``python -m spacebot montecarlo TASK.yaml --runs N --seed S ...``: the
command of `spacebot.analysis.montecarlo` (its parser and its run)."""

from __future__ import annotations

import argparse
import logging
import os
import sys

from spacebot.cli.args import AddSharedFlags, ArgumentType, Count
from spacebot.core.errors import ConfigError

_logger = logging.getLogger("spacebot")
# Runs a worker process does before fresh ones replace the pool.
RECYCLE_RUNS = 200


_seed = Count("--seed", 0)


def _confidence(text):
    from spacebot.analysis.montecarlo import CheckConfidence

    return CheckConfidence(text)


class ProgressBar:
    """A progress bar on a stream (stderr): ``[#####.....] 40/100``, redrawn
    in place on a terminal, every 10 % otherwise."""

    def __init__(self, what: str, stream=None, width: int = 30):
        self._what, self._width = what, width
        self._stream = sys.stderr if stream is None else stream
        self._tty = getattr(self._stream, "isatty", lambda: False)()
        self._shown = -1

    def __call__(self, done: int, total: int):
        tenth = 10 * done // total
        if not self._tty and tenth == self._shown and done != total:
            return
        self._shown = tenth
        filled = self._width * done // total
        bar = "#" * filled + "." * (self._width - filled)
        end = "\n" if (done == total or not self._tty) else ""
        self._stream.write(f"\r{self._what} [{bar}] {done}/{total}{end}")
        self._stream.flush()


def _montecarlo(args):
    from spacebot.analysis.montecarlo import (
        CampaignPlan,
        MakeCampaignSpec,
        MonteCarloResult,
        RerunOne,
        RunCampaign,
    )
    from spacebot.config.studies import DEFAULT_DISPERSIONS_URL, load_dispersion_config
    from spacebot.core.files import make_output_folder
    from spacebot.core.jobs import MakeProcessPool
    from spacebot.system.jets import ParseFailedJets

    if args.runs is None and args.rerun is None:
        raise ConfigError("montecarlo needs --runs N (or --rerun SEED)")
    dispersions = load_dispersion_config(args.dispersions or DEFAULT_DISPERSIONS_URL)
    if args.out is not None:
        make_output_folder(args.out)  # an unwritable --out fails before the runs
    task = os.fspath(args.task)
    failed = ParseFailedJets(args.failed_jets)
    if args.rerun is not None:
        import dataclasses

        spec = MakeCampaignSpec(task, args.margin, dispersions, args.grid_points,
                                failed_jets=failed, payload_mass_kg=args.payload_mass)
        return dataclasses.asdict(RerunOne(spec, args.rerun))
    spec = MakeCampaignSpec(task, args.margin, dispersions, args.grid_points,
                            failed_jets=failed, payload_mass_kg=args.payload_mass)
    plan = CampaignPlan(spec)  # a bad task fails here, before any worker starts
    bar = None if args.no_progress else ProgressBar("montecarlo")
    workers = args.workers or os.cpu_count() or 1
    runs = []
    # Fresh worker processes every RECYCLE_RUNS runs a worker: pydrake keeps
    # every simulated diagram alive (a few MB a run).  (Python 3.11's
    # max_tasks_per_child can hang the pool.)
    chunk = RECYCLE_RUNS * workers
    for first in range(0, args.runs, chunk):
        indices = range(first, min(args.runs, first + chunk))

        def progress(done, total, first=first):
            if bar is not None:
                bar(first + done, args.runs)

        if workers == 1:
            runs += RunCampaign(spec, args.seed, indices, None, progress)
            continue
        with MakeProcessPool(workers) as pool:
            runs += RunCampaign(spec, args.seed, indices, pool, progress)
    result = MonteCarloResult(spec=spec, seed=args.seed, confidence=args.confidence,
                              plan_time_s=float(plan.duration), runs=runs)
    summary = result.Summary()
    if args.out is not None:
        csv, js = result.Save(args.out)
        summary["files"] = [os.fspath(csv), os.fspath(js)]
    if args.json:
        return summary
    lines = [
        f"{summary['runs']} runs (seed {summary['seed']}, margin {summary['margin']:g}) "
        f"of a {summary['plan_time_s']:.4f} s plan"
        + ("" if not summary["payload_mass_kg"]
           else f" with a {summary['payload_mass_kg']:g} kg payload"),
        f"  success: {summary['successes']}/{summary['runs']} = "
        f"{summary['success_rate']:.4f}, lower bound {summary['success_lower_bound']:.4f}"
        f" at {summary['confidence']:g} confidence",
    ]
    for key in ("p50", "p95", "p9973"):
        values = summary[key]
        lines.append(f"  {key}: " + ", ".join(f"{k} {v:.4g}" for k, v in values.items()))
    lines.append(f"  worst run {summary['worst_run']}: seed {summary['worst_seed']} "
                 "(--rerun SEED reproduces it)")
    if "files" in summary:
        lines.append(f"  wrote {', '.join(summary['files'])}")
    return "\n".join(lines)


def AddMonteCarloParser(sub) -> argparse.ArgumentParser:
    """Adds the ``montecarlo`` command to the subparsers sub.  Returns its
    parser."""
    from spacebot.analysis.montecarlo import DEFAULT_CONFIDENCE

    mc = sub.add_parser("montecarlo", help="a Monte Carlo dispersion campaign of a plan "
                        "in closed-loop simulation")
    mc.add_argument("task", help="task YAML file")
    mc.add_argument("--runs", type=Count("--runs", 1), default=None,
                    help="number of runs (required unless --rerun)")
    mc.add_argument("--seed", type=_seed, required=True,
                    help="campaign seed; run i draws from a seed of (seed, i)")
    mc.add_argument("--dispersions", default=None, metavar="FILE",
                    help="dispersion YAML (default models/dispersions.yaml)")
    mc.add_argument("--confidence", type=ArgumentType(_confidence),
                    default=DEFAULT_CONFIDENCE,
                    help="confidence of the success bound and the percentiles, in (0, 1)")
    mc.add_argument("--out", default=None, metavar="DIR",
                    help="write runs.csv and summary.json there (atomically)")
    mc.add_argument("--rerun", type=_seed, default=None, metavar="SEED",
                    help="re-run the one run of this run seed (a worst_seed) and print it")
    mc.add_argument("--no-progress", action="store_true", help="no progress bar")
    AddSharedFlags(mc, "grid-points", "failed-jets", "margin", "payload-mass", "workers",
                   "json")
    mc.set_defaults(run=_montecarlo)
    return mc


__all__ = ["AddMonteCarloParser", "ProgressBar"]


def TradeChartMain(argv=None) -> int:
    """python -m spacebot.cli.montecarlo OUT SUMMARY.json...: the trade chart
    (`spacebot.plots.montecarlo.PlotMarginTrade`) of saved campaigns (their
    summary.json, e.g. `make campaign`'s) as OUT.png and OUT.svg; prints
    their paths."""
    import json

    from spacebot.plots.common import SaveFigure
    from spacebot.plots.montecarlo import PlotMarginTrade

    parser = argparse.ArgumentParser(prog="python -m spacebot.cli.montecarlo",
                                     description=TradeChartMain.__doc__.splitlines()[0])
    parser.add_argument("out", help="figure stem: OUT.png and OUT.svg")
    parser.add_argument("summaries", nargs="+", help="campaigns' summary.json files")
    args = parser.parse_args(argv)
    summaries = []
    for name in args.summaries:
        try:
            with open(name) as f:
                summaries.append(json.load(f))
        except (OSError, ValueError) as e:
            parser.error(f"{name}: {e}")
    fig, _ = PlotMarginTrade(summaries)
    for path in SaveFigure(fig, args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(TradeChartMain())
