"""Lockstep harness speed: simulated seconds per CPU second, and the cost per aircraft.

    python benchmarks/bench_lockstep.py [--sizes 8,32,128,512] [--repeat 3] [--seconds 600]
                                        [--aircraft-seconds 76800] [--native]

Flies the built-in mission's first ``--seconds`` of simulated time (transit, spacing, the
start of the polish) for every fleet size, ``--repeat`` times (seeds 1, 2, ...), and prints
the medians of CPU time (``time.process_time``): simulated seconds per CPU second for the
whole fleet, and CPU microseconds per aircraft per simulated second. A large fleet flies
fewer seconds, at most ``--aircraft-seconds`` / n, so n = 512 stays affordable (the
mission's area is 2.6 x 2 km); the ratio n = 128 / n = 8 is only printed when both flew the
same seconds, since the phases' costs differ. ``--native`` measures the compiled copy of the
same source (``campaign --native``): the benchmark builds it if needed and runs itself again in a
fresh process with the build first on its path.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from ata_companion import lockstep
from ata_companion.campaign import identity, native
from ata_companion.core import machine
from ata_companion.mission import Mission, load_mission


def cpu_per_run_s(mission: Mission, vehicles: int, seconds: float, repeat: int) -> float:
    """Median CPU seconds of ``repeat`` runs (seeds 1..repeat) of ``seconds`` simulated."""
    cpus = []
    for seed in range(1, repeat + 1):
        start = time.process_time()
        lockstep.simulate(mission, vehicles, seed=seed, max_time_s=seconds, record_period_s=1e9)
        cpus.append(time.process_time() - start)
    return statistics.median(cpus)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="8,32,128,512", help="fleet sizes, comma-separated")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=600.0, help="simulated seconds per run")
    parser.add_argument("--aircraft-seconds", type=float, default=128 * 600.0,
                        help="cap on vehicles x simulated seconds per run")
    parser.add_argument("--native", action="store_true", help="measure the mypyc-compiled copy (the native extra)")
    args = parser.parse_args()
    if args.native and not identity.is_compiled(machine.__file__):
        _run_compiled()
    mission = load_mission(None)
    per_aircraft_us: dict[int, tuple[float, float]] = {}
    print(f"core: {'compiled' if identity.is_compiled(machine.__file__) else 'interpreted'} ({machine.__file__})")
    print(f"built-in mission, medians of {args.repeat} runs (seeds 1-{args.repeat}), CPU = time.process_time")
    print(f"{'n':>5} {'sim s':>6} {'CPU s':>7} {'sim s / CPU s':>14} {'us CPU per aircraft per sim s':>30}")
    for vehicles in (int(v) for v in args.sizes.split(",")):
        seconds = min(args.seconds, args.aircraft_seconds / vehicles)
        cpu_s = cpu_per_run_s(mission, vehicles, seconds, args.repeat)
        us = 1e6 * cpu_s / (vehicles * seconds)
        per_aircraft_us[vehicles] = (seconds, us)
        print(f"{vehicles:>5} {seconds:>6.0f} {cpu_s:>7.2f} {seconds / cpu_s:>14.1f} {us:>30.0f}", flush=True)
    if 8 in per_aircraft_us and 128 in per_aircraft_us and per_aircraft_us[8][0] == per_aircraft_us[128][0]:
        print(f"per-aircraft cost n = 128 / n = 8: {per_aircraft_us[128][1] / per_aircraft_us[8][1]:.2f}")


def _run_compiled() -> None:
    """This benchmark again, in a process that imports the compiled build first; never returns."""
    build = native.ensure_built(say=lambda message: print(message, flush=True))
    boot = f"import runpy, sys; sys.path.insert(0, {str(build)!r}); sys.argv = {sys.argv!r}; " \
           f"runpy.run_path({__file__!r}, run_name='__main__')"
    os.execve(sys.executable, [sys.executable, "-c", boot], native.child_environment())


if __name__ == "__main__":
    main()
