"""``ata-companion export``: the mission on a map, to check it in QGroundControl or Google Earth.

    ata-companion export --config FILE --format plan|geojson|kml|yaml [--out FILE]

Writes the mission area, every curve of the schedule (Q_0, Q'_0, Q''_0, ...) and the subtask
trajectories in latitude and longitude (``geo.export``), to stdout by default. A ``.plan``
has no names for its fence polygons, so for it the order (``geoFence polygons: 0 area,
1 Q_0, ...``) goes to stderr. ``yaml`` is the mission itself with every file reference
replaced by the geometry it gave: one self-contained file with the same hash, for programs
that read only inline missions (``ata-sitl``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from ata_companion.errors import ConfigError
from ata_companion.geo.export import EXPORT_FORMATS, export_mission, mission_outlines
from ata_companion.geo.plan import legend
from ata_companion.mission import Mission, load_mission


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("export", help="write the mission's area, curves and trajectories as .plan, GeoJSON or KML")
    parser.add_argument("--config", metavar="FILE", default=None, help="mission file (default: the built-in Monterey Bay mission)")
    parser.add_argument("--format", choices=(*EXPORT_FORMATS, "yaml"), required=True,
                        help="plan (QGroundControl), geojson or kml (Google Earth), yaml (the mission, self-contained)")
    parser.add_argument("--out", metavar="FILE", default=None, help="write here instead of stdout")
    parser.set_defaults(func=run)


EXTENSIONS = {"plan": (".plan",), "geojson": (".geojson", ".json"), "kml": (".kml",), "yaml": (".yaml", ".yml")}
"""The file extensions each ``--format`` may be written under (or none at all)."""


def run(args: argparse.Namespace) -> int:
    mission = load_mission(args.config)
    if args.out is not None:
        check_out(args.out, args.format, mission)
    text = inline_yaml(mission) if args.format == "yaml" else export_mission(mission, args.format)
    if args.out is None:
        sys.stdout.write(text)
    else:
        try:
            Path(args.out).write_text(text, encoding="utf-8")
        except OSError as exc:
            raise ConfigError("--out", f"cannot write the export: {exc.strerror}", args.out) from None
    if args.format == "plan":
        print(legend(mission_outlines(mission)), file=sys.stderr)
    return 0


def check_out(out: str, fmt: str, mission: Mission) -> None:
    """``--out``: never the mission file itself (``--out`` = ``--config`` replaced the mission
    with KML), and no extension another format owns (KML in a ``.plan`` fails in
    QGroundControl, far from the command that wrote it)."""
    target, source = Path(out), Path(mission.path)
    if target.resolve() == source.resolve() or (target.exists() and source.exists() and target.samefile(source)):
        raise ConfigError("--out", "is the mission file itself: the export would overwrite it", out)
    suffix = target.suffix.lower()
    if suffix and suffix not in EXTENSIONS[fmt]:
        raise ConfigError("--out", f"a {fmt} export goes to a {' or '.join(EXTENSIONS[fmt])} file (or one without an "
                          f"extension), not {target.suffix}", out)


def inline_yaml(mission: Mission) -> str:
    """The mission with its file references resolved; it loads with the same hash."""
    header = f"# {mission.name}: {mission.path} with its file references resolved (same mission hash)\n"
    return header + yaml.safe_dump(dict(mission.document), sort_keys=False, default_flow_style=None)
