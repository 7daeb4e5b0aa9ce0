"""``ata-companion campaign``: Monte-Carlo sweeps of lockstep runs, with the outcome table.

Each run is one lockstep simulation (deterministic for its job) over a grid of fleet sizes,
seeds, fault axes (``--faults none,sensors,sensors+wind``) and noise settings. Runs go to a
local process pool (``--jobs``; ``--native``: on a compiled copy of the same source, see
``campaign.native``) or an existing Dask cluster (``--scheduler``; with ``--native`` each
worker runs the copy it built, ``--build-native``); every worker must run this process's code
(``campaign.identity``). ``--out`` keeps every finished run, so a rerun with the same file
goes on where the last one stopped, and says how many of its runs other code flew. The
table (stdout, and ``--report DIR`` with CSV and plots) counts each outcome with its
one-sided 95 % Clopper-Pearson bounds, silent wrong allocations loudest. The work is in the
``ata_companion.campaign`` package; this module is the command line.

Exit status: 0, or 1 when any run was silently wrong or raised (2: a mistake in the options).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path

from ata_companion import lockstep
from ata_companion.campaign import identity, native, table
from ata_companion.campaign.axes import CLEAN, NOISE_MODES, Axis, parse_axes, parse_numbers
from ata_companion.campaign.executors import DaskExecutor, Executor, LocalExecutor
from ata_companion.campaign.jobs import make_jobs
from ata_companion.campaign.progress import CampaignProgress
from ata_companion.campaign.report import write_report
from ata_companion.campaign.runner import run_campaign
from ata_companion.campaign.store import ResultsFile, read_finished
from ata_companion.commands.common import FLEET_SIZE_HINT_HELP, create_report_dir, load_with_overrides
from ata_companion.errors import ConfigError
from ata_companion.mission import MAX_FLEET, Mission

MAX_RUNS = 100_000
"""Most runs one campaign may grid (sizes x seeds x fault axes x noise settings): ten times
any sweep flown so far, yet a finite list; ``--seeds 1-100000000`` grew memory for minutes
before the first run."""

JOBS_PER_CPU = 4
"""``--jobs`` at most this many processes per CPU: more only fight for the cores (5000 hung
the machine spawning them)."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("campaign", help="Monte-Carlo sweep of lockstep runs over fleet sizes, seeds and faults")
    parser.add_argument("--config", metavar="FILE", default=None, help="mission file (default: the built-in mission)")
    parser.add_argument("--fleet-size-hint", metavar="N|none", default=None,
                        help=FLEET_SIZE_HINT_HELP)
    parser.add_argument("--sizes", default="32", help="fleet sizes, e.g. 6,8,16,32,64,128 or 8-12")
    parser.add_argument("--seeds", default="1-10", help="seeds, e.g. 1-20 or 1,5,9")
    parser.add_argument("--faults", metavar="AXES", default=None,
                        help="fault axes, comma-separated; profiles within one axis joined by '+', "
                             "e.g. none,sensors,wind,sensors+wind,lost@polish (default: one axis, the mission's "
                             "simulation.faults, none if it has none)")
    parser.add_argument("--noise", choices=tuple(NOISE_MODES), default="both",
                        help="the mission's own sensor noise (simulation.sensor_noise): off, on or both (default)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="local worker processes (ignored with --scheduler)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="send the runs to this Dask scheduler, e.g. tcp://HOST:8786 (the dask extra)")
    parser.add_argument("--native", action="store_true",
                        help="run on a mypyc-compiled copy of the same source, built and cached on first use (the "
                             "native extra); the same results, faster. With --scheduler every worker must run its own: "
                             "PYTHONPATH=$(ata-companion campaign --build-native) dask worker ADDRESS")
    parser.add_argument("--build-native", action="store_true",
                        help="only build the compiled copy (if this source has none yet) and print its directory")
    parser.add_argument("--out", metavar="FILE", default=None,
                        help="results file, one JSON line per finished run; a rerun skips the runs in it")
    parser.add_argument("--report", metavar="DIR", default=None,
                        help="write table.md, table.csv, runs.jsonl and the plots here")
    parser.set_defaults(func=run)


def _axes(text: str | None, mission: Mission) -> list[Axis]:
    """``--faults``' axes, or without it the one the mission's ``simulation.faults`` names."""
    if text is not None:
        return parse_axes(text)
    names = lockstep.mission_faults(mission).names
    try:
        return parse_axes("+".join(names) or CLEAN)
    except ConfigError as exc:  # link profiles: a campaign is lockstep
        raise ConfigError("simulation.faults", exc.problem, ",".join(names)) from None


def run(args: argparse.Namespace) -> int:
    if args.build_native:
        print(_native_build())
        return 0
    mission = load_with_overrides(args.config, args.fleet_size_hint)  # the hint in the document workers fly
    sizes = parse_numbers(args.sizes, "--sizes", high=MAX_FLEET, max_count=MAX_RUNS)
    seeds = parse_numbers(args.seeds, "--seeds", low=0, max_count=MAX_RUNS)  # seed 0 as in simulate
    axes = _axes(args.faults, mission)
    grid = (len(sizes), len(seeds), len(axes), len(NOISE_MODES[args.noise]))
    if math.prod(grid) > MAX_RUNS:
        raise ConfigError("--sizes x --seeds x --faults x --noise",
                          f"{' x '.join(map(str, grid))} = {math.prod(grid)} runs, more than {MAX_RUNS}")
    max_jobs = JOBS_PER_CPU * (os.cpu_count() or 1)
    if args.jobs < 1:
        raise ConfigError("--jobs", "must be at least 1", args.jobs)
    if args.jobs > max_jobs:
        raise ConfigError("--jobs", f"must be at most {max_jobs} ({JOBS_PER_CPU} per CPU of this machine)", args.jobs)
    for n in sizes:  # fail fast, here, on a world the mission cannot build (not in a worker)
        lockstep.make_world(mission, n, seeds[0])
    if args.report:
        create_report_dir(args.report)  # now, not after every run
    jobs = make_jobs(mission, sizes, seeds, [axis.name for axis in axes], NOISE_MODES[args.noise], native=args.native)
    finished = read_finished(args.out) if args.out else {}
    resumed = [finished[job.key] for job in jobs if job.key in finished]
    _say_other_code(resumed)
    built = _native_build() if args.native and not args.scheduler else None
    results_file = ResultsFile(args.out) if args.out else None
    signal.signal(signal.SIGTERM, _stop_on_sigterm)  # a kill ends the workers too, as Ctrl-C does
    try:
        executor: Executor = DaskExecutor(args.scheduler, native=args.native) if args.scheduler \
            else LocalExecutor(args.jobs, built)
        try:
            outcome = run_campaign(jobs, executor, finished=finished, results_file=results_file,
                                   progress=CampaignProgress(len(jobs), resumed))
        except BaseException:  # Ctrl-C above all: every finished run is in --out already
            executor.abandon()
            raise
        executor.close()
    finally:
        if results_file is not None:
            results_file.close()
    rows = table.rows(outcome.results)
    print(table.markdown(rows))
    if args.report:
        out = write_report(args.report, outcome.results)
        print(f"report: {Path(out).resolve()}", file=sys.stderr)
    wrong = sum(row.rates["silent_wrong"].k for row in rows)
    return 1 if wrong or outcome.errors else 0


def _say_other_code(resumed: list[dict[str, object]]) -> None:
    """Runs of ``--out`` that other code flew are kept and counted, but never without a word.

    A digest differs after any edit of the package, a comment included, so the runs are not
    thrown away; the user who wants this code's figures alone starts a new ``--out``.
    """
    mine = identity.code_digest()[:identity.SHORT]
    others: dict[str, int] = {}
    for summary in resumed:
        block = summary.get("campaign")
        code = str(block.get("code") or "unrecorded") if isinstance(block, dict) else "unrecorded"
        if code != mine:
            others[code] = others.get(code, 0) + 1
    if others:
        flown = ", ".join(f"{count} by {code}" for code, count in sorted(others.items()))
        print(f"campaign: {sum(others.values())} of the {len(resumed)} runs already in --out were flown by other code "
              f"than this one ({mine}): {flown}; they are counted here, a new --out flies this code alone",
              file=sys.stderr)


def _native_build() -> Path:
    """The compiled copy of this source (``campaign.native``); a failed build is the user's to fix, said plainly."""
    try:
        return native.ensure_built(say=lambda message: print(message, file=sys.stderr, flush=True))
    except native.NativeBuildError as exc:
        raise ConfigError("--native", str(exc)) from None


def _stop_on_sigterm(signum: int, frame: object) -> None:
    """SIGTERM (``kill``, a batch system's end of job) stops the campaign as Ctrl-C does, exit 143.

    Without it the process died at once and left its pool's workers flying the runs they had
    been handed, with nobody to collect them.
    """
    raise SystemExit(128 + signal.SIGTERM)
