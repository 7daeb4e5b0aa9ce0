"""Lockstep harness speed: simulated seconds per wall second and cost per machine step.

    python benchmarks/bench_lockstep.py [--vehicles 32] [--repeat 3] [--seconds 600]

Runs the built-in mission's first ``--seconds`` of simulated time (transit, spacing, polish)
``--repeat`` times and prints the median.
"""

from __future__ import annotations

import argparse
import statistics
import time

from ata_companion import lockstep
from ata_companion.mission import load_mission


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=32)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=600.0)
    args = parser.parse_args()
    mission = load_mission(None)
    walls = []
    for k in range(args.repeat):
        start = time.perf_counter()
        lockstep.simulate(mission, args.vehicles, seed=k + 1, max_time_s=args.seconds, record_period_s=1e9)
        walls.append(time.perf_counter() - start)
    wall = statistics.median(walls)
    steps = args.vehicles * args.seconds / mission.spec.ata.control_period_s
    print(f"vehicles={args.vehicles} simulated={args.seconds:.0f} s runs={args.repeat}")
    print(f"median wall {wall:.2f} s  ->  {args.seconds / wall:.1f} simulated s per wall s")
    print(f"median {wall / steps * 1e6:.1f} us per machine step (world, radar and harness included)")


if __name__ == "__main__":
    main()
