"""``ata-companion trigger``: the one broadcast that starts the fleet (mission hash and t0)."""

from __future__ import annotations

import argparse
import asyncio
import sys
from typing import Any

from ata_companion.commands.common import check_number, fail, setup_logging, url_from_arg
from ata_companion.errors import AtaError

__all__ = ["add_parser", "trigger_command"]

MAX_START_IN_S = 3600.0
"""t0 at most an hour ahead: every agent ignores a trigger whose t0 lies further ahead
(``TriggerFilter``'s ``max_lead_s``), so a larger ``--start-in`` would be sent and dropped in
silence (``1e12`` put t0 31,700 years away; ``1e300`` broke the packing)."""

MAX_WAIT_S = 86_400.0
"""The longest wait for an autopilot's GPS time worth asking for (``nan`` used to wait forever)."""


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    parser = subparsers.add_parser(
        "trigger", help="broadcast the start (mission hash, t0 in GPS time) to the fleet",
        description="Send the one ATA broadcast: the mission's hash and the start time t0.",
    )
    parser.add_argument("--connect", required=True, metavar="URL", help="ground station link, e.g. udpout:127.0.0.1:14400")
    parser.add_argument("--config", required=True, metavar="FILE", help="mission file (YAML)")
    parser.add_argument("--start-in", type=float, default=10.0, metavar="SECONDS",
                        help="t0 = the autopilots' GPS time now + SECONDS (autopilot time, 0..3600; default 10)")
    parser.add_argument("--signing-key", metavar="FILE", help="MAVLink2-sign the trigger with this 32-byte key")
    parser.add_argument("--wait", type=float, default=15.0, metavar="SECONDS", help="how long to wait for an autopilot's GPS time")
    parser.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    parser.set_defaults(func=trigger_command)
    return parser


def trigger_command(args: argparse.Namespace) -> int:
    """``ata-companion trigger``: 0 once sent, 1 if no autopilot time was heard, 2 on misuse."""
    from ata_companion.link.trigger import load_signing_key
    from ata_companion.mission import load_mission

    setup_logging(args.log_level)
    try:
        check_number("--start-in", args.start_in, 0.0, MAX_START_IN_S, " s")
        check_number("--wait", args.wait, 0.0, MAX_WAIT_S, " s", above_low=True)
        mission = load_mission(args.config)
        url = url_from_arg("--connect", args.connect)
        key = load_signing_key(args.signing_key) if args.signing_key else None
    except (AtaError, ValueError) as exc:
        return fail(str(exc))
    try:
        trigger = asyncio.run(_trigger(url, mission.hash_bytes, args.start_in, key, args.wait))
    except AtaError as exc:
        print(f"ata-companion: {exc}", file=sys.stderr)
        return 1
    print(f"trigger {trigger.trigger_id:08x} sent: mission {mission.hash_bytes.hex()[:12]}, t0 = {trigger.t0_gps_s:.3f} (GPS)")
    return 0


async def _trigger(url: Any, mission_hash: bytes, start_in_s: float, key: bytes | None, wait_s: float) -> Any:
    from ata_companion.link.transport import open_transport
    from ata_companion.link.trigger import send_trigger

    transport = await open_transport(url)
    try:
        return await send_trigger(transport, mission_hash, start_in_s, signing_key=key, wait_s=wait_s)
    finally:
        await asyncio.sleep(0.05)  # let the datagrams leave before the socket closes
        transport.close()
