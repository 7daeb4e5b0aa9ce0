"""How far apart the fleet's n estimates are at the first decision, seed by seed.

    python benchmarks/bench_count_spread.py [--vehicles 32] [--seeds 1-20] [--faults sensors]
                                            [--pinning-rate R] [--jobs 2]

Flies the built-in mission in lockstep up to the end of its first curve's measuring window and
reads every aircraft's ``decision`` record: the standard deviation of n_raw - n over the fleet,
its largest |n_raw - n|, and how many aircraft abstained (one is enough for the fleet to fly
the curve again). A decided aircraft needs |n_raw - n| <= 0.3, and four of its standard errors
inside the rest of the 0.5 to the next integer, so the spread is what the optimistic first
flight's success rate rests on.

``--pinning-rate`` flies the phase steering with another slope at mid-slot than
``spacing.PHASE_PINNING_RATE_1_S`` (the study behind that constant's value).
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ata_companion import lockstep
from ata_companion.campaign.axes import parse_numbers
from ata_companion.core import plan, spacing
from ata_companion.errors import ConfigError
from ata_companion.mission import load_mission
from sitl.faults import parse_faults


def _first_decision_s() -> float:
    """Just past the first curve's decision (the curve the hint gives, flown optimistically)."""
    spec = load_mission(None).spec
    first = plan.plan_iteration(spec, 0, plan.schedule_m(spec)[0], 0.0, full=False)
    return first.t_check_s + 1.0


def one(job: tuple[int, int, str, float | None, float]) -> tuple[int, int, float, float]:
    vehicles, seed, faults, pinning_rate, until_s = job
    if pinning_rate is not None:
        spacing.PHASE_PINNING_RATE_1_S = pinning_rate
    run = lockstep.simulate(load_mission(None), vehicles, seed, faults=parse_faults(faults), max_time_s=until_s)
    decisions = [r for r in run.events if r["event"] == "decision" and r["iteration"] == 0]
    errors = np.array([r["n_estimate_raw"] - vehicles for r in decisions if r.get("n_estimate_raw") is not None])
    abstained = sum(bool(r["abstained"]) for r in decisions)
    if errors.size == 0:
        return seed, abstained, float("nan"), float("nan")
    return seed, abstained, float(np.std(errors)), float(np.max(np.abs(errors)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vehicles", type=int, default=32)
    parser.add_argument("--seeds", default="1-20", help="a range 1-20 or a list 1,3,5")
    parser.add_argument("--faults", default="sensors", help="fault profiles, as for simulate ('' for none)")
    parser.add_argument("--pinning-rate", type=float, default=None, metavar="R",
                        help=f"phase steering slope at mid-slot, 1/s (default {spacing.PHASE_PINNING_RATE_1_S})")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    faults = "" if args.faults == "none" else args.faults
    try:
        seeds = parse_numbers(args.seeds, "--seeds")
    except ConfigError as exc:
        parser.error(str(exc))
    until_s = _first_decision_s()
    jobs = [(args.vehicles, seed, faults, args.pinning_rate, until_s) for seed in seeds]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(one, jobs))
    rate = spacing.PHASE_PINNING_RATE_1_S if args.pinning_rate is None else args.pinning_rate
    print(f"built-in mission, n = {args.vehicles}, faults {args.faults or 'none'}, pinning rate {rate:g} /s; "
          "first curve's decision")
    print("seed  abstained  std(n_raw - n)  max |n_raw - n|")
    for seed, abstained, std, worst in rows:
        print(f"{seed:4d}  {abstained:9d}  {std:14.3f}  {worst:15.3f}")
    stds = [r[2] for r in rows if r[2] == r[2]]
    worsts = [r[3] for r in rows if r[3] == r[3]]
    print(f"mean std {statistics.fmean(stds):.3f}, worst seed's largest error {max(worsts):.3f}, "
          f"runs with an abstainer {sum(r[1] > 0 for r in rows)}/{len(rows)}")


if __name__ == "__main__":
    main()
