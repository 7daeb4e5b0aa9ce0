"""The compiled copy (``campaign --native``) beside the interpreted source: speed, and the same records.

    python benchmarks/bench_native.py [--sizes 8,32] [--seeds 1-3] [--faults sensors] [--config FILE]

Builds (or reuses) the mypyc build of this source (``ata_companion.campaign.native``), then
flies every (size, seed) whole, once interpreted and once compiled, each in a fresh process,
the two interleaved so a change in the machine's load reaches both. Prints each pair's CPU
time (``time.process_time`` in the child, the run alone) and whether the two runs' summaries
(``wall_s`` aside) and every record are identical, then the medians per size and their ratio.
Exit status 1 if any pair differs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

from ata_companion.campaign import native
from ata_companion.campaign.axes import parse_numbers
from ata_companion.errors import ConfigError

CHILD = """
import sys
if {path!r}:
    sys.path.insert(0, {path!r})
import hashlib, json, time
from ata_companion import lockstep
from ata_companion.campaign.identity import is_compiled
from ata_companion.core import machine
from ata_companion.mission import load_mission
from sitl.faults import parse_faults
mission = load_mission({config!r})
faults = parse_faults({faults!r} or None)
start = time.process_time()
run = lockstep.simulate(mission, {vehicles}, seed={seed}, faults=faults, record_period_s=1e9)
cpu_s = time.process_time() - start
summary = dict(run.summary)
summary.pop("wall_s")
digest = hashlib.sha256(json.dumps([summary, run.events], sort_keys=True, default=str).encode()).hexdigest()
print(json.dumps({{"cpu_s": cpu_s, "digest": digest, "t_end_s": summary["t_end_s"],
                  "outcome": summary["outcome"], "compiled": is_compiled(machine.__file__)}}))
"""


def fly(path: str, config: str | None, vehicles: int, seed: int, faults: str) -> dict:
    """One whole run in a fresh process: interpreted (``path`` empty) or from the build at ``path``."""
    script = CHILD.format(path=path, config=config, vehicles=vehicles, seed=seed, faults=faults)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=native.child_environment(), check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="8,32")
    parser.add_argument("--seeds", default="1-3")
    parser.add_argument("--faults", default="", help="fault profiles, comma-separated (default: none)")
    parser.add_argument("--config", default=None, help="mission file (default: the built-in mission)")
    args = parser.parse_args()
    try:
        sizes = parse_numbers(args.sizes, "--sizes")
        seeds = parse_numbers(args.seeds, "--seeds")
    except ConfigError as exc:
        parser.error(str(exc))
    build = native.ensure_built(say=lambda message: print(message, flush=True))
    print(f"build: {build}")
    print(f"{'n':>4} {'seed':>4} {'sim s':>7} {'interpreted CPU s':>18} {'compiled CPU s':>15} {'ratio':>6}  same records")
    differing = 0
    for vehicles in sizes:
        pairs = []
        for seed in seeds:
            plain = fly("", args.config, vehicles, seed, args.faults)
            compiled = fly(str(build), args.config, vehicles, seed, args.faults)
            if plain["compiled"] or not compiled["compiled"]:
                raise SystemExit("the two processes did not import what they should (interpreted / compiled)")
            same = plain["digest"] == compiled["digest"]
            differing += not same
            pairs.append((plain["cpu_s"], compiled["cpu_s"]))
            print(f"{vehicles:>4} {seed:>4} {plain['t_end_s']:>7.0f} {plain['cpu_s']:>18.2f} {compiled['cpu_s']:>15.2f} "
                  f"{plain['cpu_s'] / compiled['cpu_s']:>6.2f}  {'yes' if same else 'NO'}", flush=True)
        plain_s = statistics.median(p for p, _ in pairs)
        compiled_s = statistics.median(c for _, c in pairs)
        print(f"n = {vehicles}: median CPU s interpreted {plain_s:.2f}, compiled {compiled_s:.2f}, "
              f"ratio of medians {plain_s / compiled_s:.2f}, median of ratios "
              f"{statistics.median(p / c for p, c in pairs):.2f}")
    print(f"pairs with different records: {differing}")
    return 1 if differing else 0


if __name__ == "__main__":
    raise SystemExit(main())
