"""``ata-companion simulate``: one lockstep run of a whole fleet, with its report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ata_companion import lockstep, report
from ata_companion.commands.common import (
    FAULTS_HELP, FLEET_SIZE_HINT_HELP, create_report_dir, faults_from_arg, load_with_overrides,
    say_mission_faults,
)
from ata_companion.errors import ConfigError
from ata_companion.mission import MAX_FLEET


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("simulate", help="fly a whole fleet in-process (lockstep, no MAVLink)")
    add_fleet_arguments(parser)
    parser.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                        help="simulate the mission's sensor noise (default: the mission's simulation.noise)")
    parser.add_argument("--faults", metavar="NAME[,NAME...]", default=None, help=FAULTS_HELP)
    parser.add_argument("--report", metavar="DIR", default=None,
                        help="write the report here: summary.json, events.jsonl, tracks, mission.yaml, figures, "
                        "flight.gif, report.html")
    parser.set_defaults(func=run)


def add_fleet_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="FILE", default=None, help="mission file (default: the built-in Monterey Bay mission)")
    parser.add_argument("--vehicles", metavar="N", type=int, default=32, help="fleet size (default 32)")
    parser.add_argument("--seed", metavar="S", type=int, default=1, help="random seed (default 1)")


    parser.add_argument("--fleet-size-hint", metavar="N|none", default=None,
                        help=FLEET_SIZE_HINT_HELP)


def check_fleet_arguments(args: argparse.Namespace) -> None:
    """Before the world is built: a fleet of 10**10 ran numpy out of memory, and a negative
    seed surfaced as ``simulation.scatter: expected non-negative integer``."""
    if not 1 <= args.vehicles <= MAX_FLEET:
        raise ConfigError("--vehicles", f"must be from 1 to {MAX_FLEET} (the mission's fleet limit)", args.vehicles)
    if args.seed < 0:
        raise ConfigError("--seed", "must be a whole number >= 0", args.seed)


def run(args: argparse.Namespace) -> int:
    check_fleet_arguments(args)
    mission = load_with_overrides(args.config, args.fleet_size_hint)
    faults = lockstep.lockstep_faults(mission, faults_from_arg(args.faults))
    say_mission_faults("ata-companion simulate", args.faults, faults)
    if args.report:
        create_report_dir(args.report)  # now, not after the whole flight
    result = lockstep.simulate(mission, args.vehicles, args.seed, noise=args.noise, faults=faults)
    if args.report:
        out = report.write_report(
            args.report, mission, result.summary, result.events,
            result.track_t_s, result.track_xy_m, result.gap_error_m, result.iteration,
        )
        print(f"report: {Path(out).resolve()}", file=sys.stderr)
    summary = result.summary
    print(json.dumps({k: summary[k] for k in ("outcome", "reason", "allocation", "expected", "iterations",
                                              "t_allocated_s", "t_on_station_s", "bound_s", "wall_s")}))
    return 0 if summary["outcome"] == "allocated" else 1
