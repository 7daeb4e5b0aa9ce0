"""Campaign throughput: runs per hour through the local pool and through a Dask LocalCluster.

    python benchmarks/bench_campaign.py [--runs 8] [--repeat 3] [--workers 2]

The same fixed set both ways: ``--runs`` clean runs (seeds 1..runs) of the four-quadrotor
test mission (``tests/data/sitl_tiny.yaml``, about 3 s of CPU each), flown through
``campaign.runner.run_campaign`` (the loop the command runs) on ``--workers`` local processes
(``--jobs``) and on a LocalCluster of as many single-threaded worker processes (what
``--scheduler`` reaches). The pool and the cluster are started outside the timing, as a
long campaign amortises them; each executor's first pass warms its workers' imports and is
not counted, and the timed passes alternate between the two (a change in the machine's load
hits both). Prints the median runs per hour of ``--repeat`` passes each, the executor's share
of the workers' time (``timed_pass``) and the ratio.
Needs the dask extra (``pip install -e '.[dask]'``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Sequence
from pathlib import Path

from ata_companion.campaign.executors import DaskExecutor, Executor, LocalExecutor
from ata_companion.campaign.jobs import Job, make_jobs
from ata_companion.campaign.runner import run_campaign
from ata_companion.mission import load_mission

TINY = Path(__file__).resolve().parents[1] / "tests" / "data" / "sitl_tiny.yaml"


def timed_pass(executor: Executor, jobs: Sequence[Job], workers: int) -> tuple[float, float]:
    """One timed pass: runs per hour, and the share of the workers' time not spent in a run.

    The share (1 - the runs' own ``wall_s`` over workers x elapsed) is the executor's cost:
    dispatch, transfer, idle workers at the end. The rest of any difference is how fast the
    runs themselves went, which on a busy machine is the CPU the workers were given.
    """
    start = time.perf_counter()
    outcome = run_campaign(jobs, executor)
    elapsed_s = time.perf_counter() - start
    assert not outcome.errors and len(outcome.results) == len(jobs)
    in_runs_s = sum(summary["wall_s"] for summary in outcome.results)
    return len(jobs) * 3600.0 / elapsed_s, 1.0 - in_runs_s / (workers * elapsed_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from distributed import LocalCluster

    mission = load_mission(TINY)
    jobs = make_jobs(mission, [4], list(range(1, args.runs + 1)), ["none"], (False,))
    passes: dict[str, list[tuple[float, float]]] = {"local": [], "dask": []}
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        local = LocalExecutor(args.workers)
        dask = DaskExecutor(cluster.scheduler_address)
        try:
            for executor in (local, dask):  # warm-up: the workers' imports and mission parse
                run_campaign(jobs[: args.workers], executor)
            for _ in range(args.repeat):  # interleaved, so a change in the machine's load hits both
                passes["local"].append(timed_pass(local, jobs, args.workers))
                passes["dask"].append(timed_pass(dask, jobs, args.workers))
        finally:
            local.close()
            dask.close()
    print(f"{args.runs} runs of {TINY.name} (4 vehicles, clean), {args.repeat} passes after a warm-up, {args.workers} workers")
    medians = {}
    for name, label in (("local", f"local --jobs {args.workers}"), ("dask", f"Dask LocalCluster, {args.workers} workers")):
        rates = [rate for rate, _ in passes[name]]
        medians[name] = statistics.median(rates)
        overhead = statistics.median(share for _, share in passes[name])
        print(f"{label:30s} median {medians[name]:6.0f} runs/h, executor share {100 * overhead:4.1f} % "
              f"(passes: {', '.join(f'{r:.0f}' for r in rates)})")
    print(f"Dask / local: {medians['dask'] / medians['local']:.2f}")


if __name__ == "__main__":
    main()
