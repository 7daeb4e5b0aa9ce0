"""A run's files: what a report directory holds, written once and read back to redraw it.

``summary.json``, ``events.jsonl``, ``trajectories.npz`` and ``mission.yaml`` are the run; the
figures, the animation and ``report.html`` are drawn from them alone, so ``ata-companion
report DIR`` can redraw a report on another machine, or after the drawing code changed.
``mission.yaml`` is the mission self-contained (file references resolved, same hash), so the
curves can be rebuilt even when the original mission file and its references are gone.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ata_companion.commands.export import inline_yaml
from ata_companion.errors import ConfigError
from ata_companion.mission import Mission, load_mission

SUMMARY = "summary.json"
EVENTS = "events.jsonl"
TRACKS = "trajectories.npz"
MISSION = "mission.yaml"


@dataclass(frozen=True)
class RunFiles:
    """One run's data. Tracks are absent when the run ended before t0 (nothing was flown)."""

    mission: Mission
    summary: Mapping[str, Any]
    events: Sequence[Mapping[str, Any]]
    track_t_s: np.ndarray | None = None
    track_xy_m: np.ndarray | None = None
    gap_error_m: np.ndarray | None = None
    iteration: np.ndarray | None = None

    @property
    def has_tracks(self) -> bool:
        return self.track_t_s is not None and self.track_xy_m is not None and len(self.track_t_s) > 0

    @property
    def vehicles(self) -> int:
        if self.track_xy_m is not None:
            return int(self.track_xy_m.shape[1])
        return int(self.summary.get("vehicles") or 0)


def write_run_files(out: Path, run: RunFiles) -> None:
    """The run's own files (not the drawings) into ``out``."""
    (out / SUMMARY).write_text(json.dumps(run.summary, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    with (out / EVENTS).open("w", encoding="utf-8") as handle:
        for event in run.events:
            handle.write(json.dumps(event, sort_keys=False) + "\n")
    (out / MISSION).write_text(inline_yaml(run.mission), encoding="utf-8")
    if run.has_tracks:
        arrays: dict[str, np.ndarray] = {"t_s": run.track_t_s, "xy_m": run.track_xy_m}  # type: ignore[dict-item]
        if run.gap_error_m is not None:
            arrays["gap_error_m"] = run.gap_error_m
        if run.iteration is not None:
            arrays["iteration"] = run.iteration
        np.savez_compressed(out / TRACKS, **arrays)


def load_run(directory: str | Path, config: str | Path | None = None) -> RunFiles:
    """Read a report directory back; ``config`` replaces its ``mission.yaml``.

    Every problem is a ``ConfigError`` naming the file: a directory that is not a run's
    report is the user's mistake, not a crash.
    """
    root = Path(directory)
    if not root.is_dir():
        raise ConfigError(str(root), "no such report directory")
    summary = _read_json(root / SUMMARY)
    events = _read_events(root / EVENTS)
    mission_path = Path(config) if config is not None else root / MISSION
    if config is None and not mission_path.is_file():
        raise ConfigError(str(mission_path), "missing (reports written before it existed need --config FILE, the mission flown)")
    mission = load_mission(mission_path)
    if summary.get("mission") not in (None, mission.spec.name):
        raise ConfigError(str(mission_path), f"is mission {mission.spec.name!r}, but the run flew {summary['mission']!r}")
    tracks = _read_tracks(root / TRACKS)
    return RunFiles(mission=mission, summary=summary, events=events, **tracks)


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(str(path), "missing: not a run's report directory") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None


def _read_json(path: Path) -> dict[str, Any]:
    try:
        value = json.loads(_read_text(path))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{path}:{exc.lineno}", f"not valid JSON: {exc.msg}") from None
    if not isinstance(value, dict):
        raise ConfigError(str(path), "expected a JSON object")
    return value


def _read_events(path: Path) -> list[dict[str, Any]]:
    events = []
    for number, line in enumerate(_read_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        try:
            event = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}:{number}", f"not valid JSON: {exc.msg}") from None
        if not isinstance(event, dict):
            raise ConfigError(f"{path}:{number}", "expected a JSON object (one record per line)")
        events.append(event)
    return events


def _read_tracks(path: Path) -> dict[str, np.ndarray | None]:
    if not path.is_file():
        return {}  # a run stopped before t0 has none; the report is then text and timeline
    try:
        with np.load(path) as data:
            tracks = {name: data[key] if key in data else None
                      for name, key in (("track_t_s", "t_s"), ("track_xy_m", "xy_m"),
                                        ("gap_error_m", "gap_error_m"), ("iteration", "iteration"))}
    except (OSError, ValueError) as exc:
        # numpy's own message for object arrays invites loading them unsafely: never say that here
        reason = "it holds pickled objects, which a report never writes" if "pickle" in str(exc) else str(exc)
        raise ConfigError(str(path), f"not a readable .npz: {reason}") from None
    t_s, xy_m = tracks["track_t_s"], tracks["track_xy_m"]
    if t_s is None or xy_m is None or xy_m.ndim != 3 or xy_m.shape[0] != len(t_s) or xy_m.shape[2] != 2:
        raise ConfigError(str(path), "expected t_s (T) and xy_m (T x N x 2)")
    return tracks
