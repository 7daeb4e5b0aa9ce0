"""``ata-companion report DIR``: redraw a run's report (figures, animation, report.html) from its files.

A report directory from ``simulate --report DIR`` or ``--sitl`` holds the run itself
(``summary.json``, ``events.jsonl``, ``trajectories.npz``, ``mission.yaml``); everything else
is drawn from those, so a report can be redrawn after the drawing code improved, or on a
machine that has ffmpeg to add ``flight.mp4``. ``--config`` names the mission for a report
written before reports kept their ``mission.yaml``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("report", help="redraw a run's figures, animation and report.html from its files",
                            description="Redraw a run's figures, flight.gif (and flight.mp4 with ffmpeg), timeline.png "
                            "and report.html from its summary.json, events.jsonl, trajectories.npz and mission.yaml.")
    parser.add_argument("directory", metavar="DIR", help="a report directory (simulate --report DIR, or --sitl's)")
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="the mission flown (default: DIR/mission.yaml, which every report writes)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ata_companion.report import load_run, render_report
    from ata_companion.report.files import TRACKS

    files = load_run(args.directory, args.config)
    if not (Path(args.directory) / TRACKS).is_file():
        print(f"report: no {TRACKS} in {args.directory}: the figures and animation of the flight are left out "
              "(a run stopped before t0 has none)", file=sys.stderr)
    page = render_report(Path(args.directory), files)
    print(f"report: {page.resolve()}", file=sys.stderr)
    return 0
