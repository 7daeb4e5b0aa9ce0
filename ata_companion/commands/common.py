"""What every command shares: the usage-error exit, one-line errors, logging to stderr."""

from __future__ import annotations

import logging
import math
import sys
from pathlib import Path
from typing import Any

from ata_companion.errors import ConfigError, LinkError
from ata_companion.mission import Mission, load_mission, parse_mission
from sitl.faults import Faults, known_profiles, parse_faults

EXIT_USAGE = 2
"""A user's mistake: a bad option, file or key (one line on stderr, no traceback)."""

LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def fail(message: str) -> int:
    """Print a user's mistake as one line and return the usage exit status."""
    print(f"ata-companion: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def check_number(option: str, value: float, low: float, high: float, unit: str = "", *, above_low: bool = False) -> float:
    """``value`` if it is finite and in ``[low, high]`` (``(low, high]`` with ``above_low``).

    ``type=float`` lets ``nan``, ``inf`` and ``1e300`` through argparse; unchecked, they ended
    far from the command line (an OverflowError or struct.error packing the trigger, a Pacer
    with a zero period, a GUIDED target at NaN metres) or were obeyed (a t0 31,700 years
    away). Numeric options go through here before anything connects. ``unit``: ``" Hz"``.
    """
    if math.isfinite(value) and (value > low if above_low else value >= low) and value <= high:
        return value
    if above_low:
        problem = f"must be more than {low:g}{unit} and at most {high:g}{unit}"
    else:
        problem = f"must be from {low:g} to {high:g}{unit}"
    raise ConfigError(option, problem, value)


def url_from_arg(option: str, text: str) -> Any:
    """``--connect`` / ``--radar``: the parsed ``LinkUrl``; a bad one names the option."""
    from ata_companion.link.transport import parse_url

    try:
        return parse_url(text)
    except LinkError as exc:
        raise ConfigError(option, str(exc)) from None


def create_report_dir(path: str | Path, subdirectory: str = "") -> Path:
    """``--report DIR``, created (with ``subdirectory``) before anything flies.

    A report directory that cannot be made (a file of that name, no permission) used to
    fail only when the report was written, after the whole run, simulate's with a traceback.
    """
    directory = Path(path)
    try:
        (directory / subdirectory).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("--report", f"cannot create the report directory: {exc.strerror or exc}", str(path)) from None
    return directory


def setup_logging(level: str) -> None:
    logging.basicConfig(level=getattr(logging, level), format=LOG_FORMAT, stream=sys.stderr)


def faults_from_arg(text: str | None) -> Faults | None:
    """``--faults NAME[,NAME...]``: the world's fault profiles (``sitl.faults``), combined;
    None when not given (the run flies the mission's ``simulation.faults``; ``none`` is none)."""
    if text is None:
        return None
    try:
        return parse_faults(text)
    except ValueError as exc:
        raise ConfigError("--faults", str(exc), text) from None


def say_mission_faults(program: str, text: str | None, mission_faults: Faults) -> None:
    """Without ``--faults`` a run flies the mission's ``simulation.faults``: say which, once, on
    stderr, so a fault profile nobody typed is no surprise in the results."""
    if text is None and mission_faults.names:
        print(f"{program}: flying the mission's faults (simulation.faults): {','.join(mission_faults.names)} "
              "(--faults none for a clean world)", file=sys.stderr)


FAULTS_HELP = (f"fault profiles, combined left to right: {', '.join(known_profiles())}, or none "
               "(default: the mission's simulation.faults; docs/faults.md)")


FLEET_SIZE_HINT_HELP = "override the mission's ata.fleet_size_hint (none: start on the largest curve)"


def with_document_value(mission: Mission, block: str, key: str, value: Any) -> Mission:
    """The mission with ``<block>.<key>`` set (None: removed), through its document, so the
    mission a report keeps (mission.yaml) is the one flown."""
    document = dict(mission.document)
    entries = dict(document.get(block) or {})
    if value is None:
        entries.pop(key, None)
    else:
        entries[key] = value
    document[block] = entries
    return parse_mission(document, mission.path)


def load_with_overrides(config: str | None, fleet_size_hint: str | None) -> Mission:
    """The mission file, with the command line's fleet-size hint if one was given."""
    mission = load_mission(config)
    if fleet_size_hint is None:
        return mission
    if fleet_size_hint.lower() == "none":
        hint = None
    else:
        try:
            hint = int(fleet_size_hint)
        except ValueError:
            raise ConfigError("--fleet-size-hint", "expected a whole number or 'none'", fleet_size_hint) from None
        if hint < 2:
            raise ConfigError("--fleet-size-hint", "must be at least 2", hint)
    return with_document_value(mission, "ata", "fleet_size_hint", hint)
