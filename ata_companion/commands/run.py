"""``ata-companion run``: one aircraft, on its companion computer.

User mistakes (a bad URL, a missing or invalid file, a bad key) end in one line on stderr
and exit status 2, never a traceback; a run that flew but did not get an assignment exits 1,
and one whose own code failed exits 3 after handing the aircraft back.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from collections.abc import Iterator
from typing import IO, Any

from ata_companion.commands.common import check_number, fail, setup_logging, url_from_arg
from ata_companion.errors import AtaError, ConfigError

__all__ = ["add_parser", "run_command"]

SETPOINT_RATE_HZ = (4.0, 100.0)
"""``--setpoint-rate``: PX4 needs more than 2 Hz (4 leaves a margin, as ``AgentConfig`` says);
setpoints ride on telemetry asked at the same rate, and 100 Hz is far beyond what a position
controller uses, so a larger figure is a typo (``inf`` gave the Pacer a zero period)."""

MAX_ALTITUDE_M = 10_000.0
"""``--altitude-m`` above home: the ceiling the simulators accept for ``simulation.altitude_m``;
anything higher is a unit typo, not a layer."""

SYSTEM_IDS = (1, 254)
"""MAVLink system ids an aircraft may have (255 is the ground station's)."""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "run", help="fly one aircraft: wait for the trigger, run ATA, report the assignment",
        description="Run the ATA agent for one aircraft on its companion computer.",
    )
    parser.add_argument("--connect", required=True, metavar="URL",
                        help="autopilot link: udpin:0.0.0.0:14540, udpout:HOST:PORT, tcp:HOST:PORT, serial:/dev/ttyAMA0:921600")
    parser.add_argument("--radar", required=True, metavar="URL", help="radar track stream (OBSTACLE_DISTANCE_3D), same URL forms")
    parser.add_argument("--config", required=True, metavar="FILE", help="mission file (YAML)")
    parser.add_argument("--events", metavar="FILE", default="-", help="JSON-lines event log (default: stdout)")
    parser.add_argument("--tlog", metavar="FILE", default=None,
                        help="telemetry log of the autopilot link (every MAVLink frame in and out, MAVProxy's .tlog "
                        "format, appended; for MAVExplorer, mavlogdump.py, UAV Log Viewer). The radar link is not "
                        "logged. pymavlink backend only")
    parser.add_argument("--signing-key", metavar="FILE", help="accept only triggers MAVLink2-signed with this 32-byte key")
    parser.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                        help="MAVLink stack (mavsdk: PX4 only, needs the mavsdk package)")
    parser.add_argument("--system-id", type=int, metavar="N", help="aircraft system id (default: learnt from the autopilot)")
    parser.add_argument("--setpoint-rate", type=float, default=10.0, metavar="HZ", help="setpoint rate in autopilot time, 4..100 (default 10)")
    parser.add_argument("--altitude-m", type=float, metavar="M", help="this aircraft's altitude layer above home (default: keep its altitude)")
    parser.add_argument("--exit-when-done", action="store_true", help="hand back to the autopilot and exit once on station or failed")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    parser.set_defaults(func=run_command)
    return parser


@contextlib.contextmanager
def _events_stream(path: str) -> Iterator[IO[str]]:
    if path == "-":
        yield sys.stdout
        return
    try:
        stream = open(path, "a", encoding="utf-8")
    except OSError as exc:
        raise _UsageError(f"cannot open the events file {path}: {exc.strerror}") from None
    with stream:
        yield stream


class _UsageError(Exception):
    pass


def run_command(args: argparse.Namespace) -> int:
    """``ata-companion run``: returns 0 when assigned (or stopped cleanly), 1 if not, 2 on misuse."""
    from ata_companion.agent import AgentConfig
    from ata_companion.link.trigger import load_signing_key
    from ata_companion.mission import load_mission

    setup_logging(args.log_level)
    try:
        _check_numbers(args)
        mission = load_mission(args.config)
        link_url = url_from_arg("--connect", args.connect)
        radar_url = url_from_arg("--radar", args.radar)
        key = load_signing_key(args.signing_key) if args.signing_key else None
        config = AgentConfig(setpoint_rate_hz=args.setpoint_rate, system_id=args.system_id,
                             altitude_m=args.altitude_m, exit_when_done=args.exit_when_done)
        if args.tlog is not None and args.backend == "mavsdk":
            raise ConfigError("--tlog", "logs the pymavlink backend's link; MAVSDK owns its own link", args.tlog)
    except (AtaError, ValueError) as exc:
        return fail(str(exc))
    from ata_companion.core.machine import prepare_curves

    prepare_curves(mission.spec)  # now, not at the trigger: t0 follows it within seconds
    try:
        with _events_stream(args.events) as stream, _tlog(args.tlog) as tlog:
            return asyncio.run(_run(args.backend, mission, link_url, radar_url, key, config, stream, tlog))
    except (_UsageError, AtaError) as exc:
        return fail(str(exc))


def _check_numbers(args: argparse.Namespace) -> None:
    """The numeric options, before the mission loads or anything connects: ``AgentConfig``
    took ``nan`` and ``inf`` (a NaN altitude target engaged GUIDED) and named no option."""
    check_number("--setpoint-rate", args.setpoint_rate, *SETPOINT_RATE_HZ, " Hz")
    if args.altitude_m is not None:
        check_number("--altitude-m", args.altitude_m, 0.0, MAX_ALTITUDE_M, " m", above_low=True)
    if args.system_id is not None and not SYSTEM_IDS[0] <= args.system_id <= SYSTEM_IDS[1]:
        raise ConfigError("--system-id", f"must be a MAVLink system id {SYSTEM_IDS[0]}..{SYSTEM_IDS[1]}", args.system_id)


@contextlib.contextmanager
def _tlog(path: str | None) -> Iterator[Any]:
    """The autopilot link's telemetry log, if asked for: opened before the flight, closed after."""
    if path is None:
        yield None
        return
    from ata_companion.link.tlog import TlogWriter

    writer = TlogWriter.open(path)
    try:
        yield writer
    finally:
        writer.close()


async def _run(backend: str, mission: Any, link_url: Any, radar_url: Any, key: bytes | None,
               config: Any, stream: IO[str], tlog: Any = None) -> int:
    from ata_companion.agent import Agent, JsonLinesSink
    from ata_companion.link.transport import open_transport

    events = JsonLinesSink(stream)
    if backend == "mavsdk":
        from ata_companion.mavsdk_agent import MavsdkAgent

        radar = await open_transport(radar_url)
        runner: Any = MavsdkAgent(mission, str(link_url), radar, config=config, events=events, signing_key=key)
    else:
        link = await open_transport(link_url)
        if tlog is not None:
            from ata_companion.link.tlog import TlogTransport

            link = TlogTransport(link, tlog)
        radar = await open_transport(radar_url)
        runner = Agent(mission, link, radar, config=config, events=events, signing_key=key)
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(signum, runner.stop)
    result = await runner.run()
    return result.exit_code
