"""``ata-sitl`` / ``python -m sitl``: run a simulated fleet until SIGINT/SIGTERM or ``quit``.

Bad arguments or a bad mission file end with one line naming the option or YAML key and
exit code 2, never a traceback. While running, stdin takes pilot commands, one per line:

    mode <sysid> <MODE>     flip the mode switch (e.g. ``mode 3 LOITER``), no preconditions
    fail <sysid>            the aircraft goes silent and leaves the sky
    status                  one line per aircraft: true position, mode, armed
    quit                    shut down
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import math
import signal
import sys
from collections.abc import Callable
from typing import Any, TypeVar

from sitl.autopilots import AUTOPILOTS
from sitl.config import FRAMES, TICK_HZ_RANGE, SitlConfigError, load_mission
from sitl.faults import Faults, combine, known_profiles, parse_faults
from sitl.server import LinkFaults, SitlOptions, SitlServer

MAX_PORT = 65535

_Type = TypeVar("_Type", bound=Callable[[str], Any])


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        raise _UsageError(message)


def _reads(what: str) -> Callable[[_Type], _Type]:
    """Name a type function for argparse, which says ``invalid <__name__> value: 'abc'`` when
    one raises ValueError: ``invalid speed-up value``, not ``invalid _speedup value``."""
    def named(function: _Type) -> _Type:
        function.__name__ = what
        return function
    return named


@_reads("probability")
def _probability(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return value


@_reads("non-negative number")
def _non_negative(text: str) -> float:
    value = float(text)
    if not 0.0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


@_reads("speed-up")
def _speedup(text: str) -> float:
    if text in ("max", "inf"):
        return math.inf
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0 or 'max', got {text}")
    return value


@_reads("tick rate")
def _tick_hz(text: str) -> float:
    value = float(text)
    low, high = TICK_HZ_RANGE
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"must be {low:g}..{high:g} Hz (as simulation.tick_hz), got {text}")
    return value


@_reads("port")
def _port(text: str) -> int:
    value = int(text)
    if not 1 <= value <= MAX_PORT:
        raise argparse.ArgumentTypeError(f"must be a UDP port 1..{MAX_PORT}, got {text}")
    return value


@_reads("wind")
def _vector(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"must be EAST,NORTH in m/s, got {text}")
    east, north = float(parts[0]), float(parts[1])
    if not (math.isfinite(east) and math.isfinite(north)):
        raise argparse.ArgumentTypeError(f"must be finite EAST,NORTH in m/s, got {text}")
    return east, north


@_reads("failure")
def _failure(text: str) -> tuple[int, float]:
    sysid, sep, t = text.partition("@")
    if not sep:
        raise argparse.ArgumentTypeError(f"must be SYSID@SECONDS, got {text}")
    return int(sysid), _non_negative(t)


@_reads("HOST:PORT")
def _host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"must be HOST:PORT, got {text}")
    return host, _port(port)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ata-sitl", description="Simulated fleet of Dubins aircraft speaking MAVLink 2 over UDP.")
    p.add_argument("--config", required=True, help="mission YAML file")
    p.add_argument("--vehicles", type=int, default=4, help="number of aircraft (system ids 1..N)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--speedup", type=_speedup, default=1.0, help="simulated s per wall s; 'max' = as fast as possible")
    p.add_argument("--autopilot", choices=AUTOPILOTS, default="ardupilot")
    p.add_argument("--frame", choices=FRAMES, default=None, help="default: the mission's vehicle.frame")
    p.add_argument("--start", choices=("air", "ground"), default="air", help="airborne and armed, or parked and disarmed")
    p.add_argument("--base-port", type=_port, default=14540, help="aircraft i sends to 127.0.0.1:P+i")
    p.add_argument("--radar-base-port", type=_port, default=14740, help="aircraft i's radar feed goes to 127.0.0.1:P+i")
    p.add_argument("--gcs-port", type=_port, default=14400, help="ground-station socket (GCS uses udpout to it)")
    p.add_argument("--gcs-out", type=_host_port, action="append", default=[], metavar="HOST:PORT",
                   help="also push ground-station traffic here unasked (e.g. 127.0.0.1:14550 for QGroundControl)")
    p.add_argument("--tick-hz", type=_tick_hz, default=None,
                   help="simulation steps per simulated second (default: the mission's simulation.tick_hz)")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=None,
                   help="sensor noise on/off (default: the mission's simulation.noise)")
    p.add_argument("--faults", default=None, metavar="NAME[,NAME...]",
                   help=f"fault profiles, combined left to right: {', '.join(known_profiles())}, or none "
                   "(default: the mission's simulation.faults; docs/sitl.md); the switches below override them")
    p.add_argument("--loss", type=_probability, default=0.0, help="companion link packet loss, each direction")
    p.add_argument("--latency-ms", type=_non_negative, default=0.0, help="companion link latency (simulated ms)")
    p.add_argument("--jitter-ms", type=_non_negative, default=0.0, help="extra uniform latency 0..J (simulated ms)")
    p.add_argument("--radar-loss", type=_probability, default=0.0, help="radar feed datagram loss")
    p.add_argument("--radar-latency-ms", type=_non_negative, default=0.0)
    p.add_argument("--radar-miss", type=_probability, default=None, help="per-contact miss probability")
    p.add_argument("--radar-false-tracks", type=_non_negative, default=0.0, help="mean false tracks per scan")
    p.add_argument("--gps-dropout", type=_probability, default=0.0, help="probability a position fix is missing")
    p.add_argument("--wind", type=_vector, default=(0.0, 0.0), metavar="EAST,NORTH", help="mean wind, m/s (fixed wing)")
    p.add_argument("--gust-sigma", type=_non_negative, default=0.0, help="gust standard deviation, m/s")
    p.add_argument("--speed-lag-s", type=_non_negative, default=0.0)
    p.add_argument("--yaw-rate-lag-s", type=_non_negative, default=0.0)
    p.add_argument("--fail", type=_failure, action="append", default=[], metavar="SYSID@SECONDS",
                   help="aircraft SYSID goes silent at that simulated time (repeatable)")
    p.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    return p


def options_from_args(args: argparse.Namespace, mission_faults: str = "") -> SitlOptions:
    """The run's options; ``mission_faults`` (the mission's ``simulation.faults``) is flown
    when ``--faults`` is not given, as in every other shell."""
    n = args.vehicles
    if n < 1:
        raise _UsageError(f"--vehicles: must be >= 1, got {n}")
    if args.seed < 0:  # numpy's own message named no option
        raise _UsageError(f"--seed: must be >= 0, got {args.seed}")
    ranges = {
        "--base-port": (args.base_port, args.base_port + n - 1),
        "--radar-base-port": (args.radar_base_port, args.radar_base_port + n - 1),
        "--gcs-port": (args.gcs_port, args.gcs_port),
    }
    for name, (lo, hi) in ranges.items():
        if hi > MAX_PORT:
            raise _UsageError(f"{name}: {lo}+{n} vehicles runs past port {MAX_PORT}")
    names = list(ranges)
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            (lo_a, hi_a), (lo_b, hi_b) = ranges[names[a]], ranges[names[b]]
            if lo_a <= hi_b and lo_b <= hi_a:
                raise _UsageError(
                    f"{names[a]} {lo_a}..{hi_a} overlaps {names[b]} {lo_b}..{hi_b} with {n} vehicles; move one"
                )
    for sysid, _t in args.fail:
        if not 1 <= sysid <= n:
            raise _UsageError(f"--fail: system id {sysid} is not in 1..{n}")
    return SitlOptions(
        vehicles=n,
        seed=args.seed,
        speedup=args.speedup,
        autopilot=args.autopilot,
        frame=args.frame,
        base_port=args.base_port,
        radar_base_port=args.radar_base_port,
        gcs_port=args.gcs_port,
        gcs_outputs=tuple(args.gcs_out),
        tick_hz=args.tick_hz,
        start=args.start,
        noise=args.noise,
        companion_faults=LinkFaults(args.loss, args.latency_ms / 1000.0, args.jitter_ms / 1000.0),
        radar_faults=LinkFaults(args.radar_loss, args.radar_latency_ms / 1000.0, 0.0),
        faults=combine(_profiles(mission_faults if args.faults is None else args.faults), Faults(
            gps_dropout_probability=args.gps_dropout,
            radar_miss_probability=args.radar_miss,
            radar_false_tracks_per_scan=args.radar_false_tracks,
            wind_m_s=args.wind,
            gust_sigma_m_s=args.gust_sigma,
            failures_s=tuple(args.fail),
            speed_lag_s=args.speed_lag_s,
            yaw_rate_lag_s=args.yaw_rate_lag_s,
        )),
    )


def _profiles(text: str | None) -> Faults:
    try:
        return parse_faults(text)
    except ValueError as exc:
        raise _UsageError(f"--faults: {exc}") from None


def _pilot_command(server: SitlServer, line: str, stop: asyncio.Event) -> None:
    words = line.split()
    if not words:
        return
    try:
        if words[0] == "mode" and len(words) == 3:
            server.pilot_set_mode(int(words[1]), words[2].upper())
        elif words[0] == "fail" and len(words) == 2:
            server.fail(int(words[1]))
        elif words[0] == "status":
            for v in server.vehicles:
                s = server.true_state(v.system_id)
                print(
                    f"{v.system_id:3d} t={s['t_s']:.1f} x={s['x_m']:.1f} y={s['y_m']:.1f} alt={s['alt_m']:.1f} "
                    f"v={s['speed_m_s']:.1f} {s['mode']} {'ARMED' if s['armed'] else 'disarmed'}"
                    f"{'' if s['alive'] else ' FAILED'}",
                    flush=True,
                )
        elif words[0] in ("quit", "exit"):
            stop.set()
        else:
            print("commands: mode <sysid> <MODE> | fail <sysid> | status | quit", file=sys.stderr, flush=True)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)


async def _run(server: SitlServer) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    await server.open()
    reading_stdin = False
    try:
        if sys.stdin is not None and not sys.stdin.closed:
            def on_stdin() -> None:
                line = sys.stdin.readline()
                if not line:  # EOF: keep running, stop listening
                    loop.remove_reader(sys.stdin.fileno())
                    return
                _pilot_command(server, line, stop)

            loop.add_reader(sys.stdin.fileno(), on_stdin)
            reading_stdin = True
    except (OSError, ValueError, NotImplementedError):
        reading_stdin = False
    o = server.options
    n = server.n
    logging.getLogger("sitl").info(
        "%d x %s %s (%s start), speed-up %s: autopilot -> udp %s:%d..%d, radar -> %s:%d..%d, GCS socket %s:%d",
        n, server.vehicles[0].autopilot, server.vehicles[0].frame, o.start, o.speedup, o.host, o.base_port,
        o.base_port + n - 1, o.host, o.radar_base_port, o.radar_base_port + n - 1, o.host, o.gcs_port,
    )
    try:
        await server.serve(stop)
    finally:
        if reading_stdin:
            try:
                loop.remove_reader(sys.stdin.fileno())
            except (OSError, ValueError):
                pass
        server.close()


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        mission = load_mission(args.config)
        options = options_from_args(args, mission.simulation.faults)
        if args.faults is None and mission.simulation.faults:
            print(f"ata-sitl: flying the mission's faults (simulation.faults): {mission.simulation.faults}", file=sys.stderr)
        server = SitlServer(mission, options)
    except _UsageError as exc:
        print(f"ata-sitl: error: {exc}", file=sys.stderr)
        return 2
    except SitlConfigError as exc:
        print(f"ata-sitl: error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"ata-sitl: error: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(level=args.log_level, format="%(asctime)s sitl %(levelname)s %(message)s")
    try:
        asyncio.run(_run(server))
    except OSError as exc:
        print(f"ata-sitl: error: cannot open a socket ({exc.strerror}); is another simulator running?", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
