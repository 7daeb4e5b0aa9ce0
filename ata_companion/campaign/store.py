"""The resumable results file (``--out FILE``): one JSON line per finished run, written at once.

A line is a run's ``summary.json`` with its ``campaign`` block (``jobs.Job.campaign_block``);
its ``key`` is what a rerun compares to skip the runs already done. Each line is written and
flushed when its run ends, so a campaign killed at any moment loses only the runs in flight,
and at worst leaves half a last line: that line is cut off before appending, never read as a
run. Lines of other campaigns (other keys) may share the file; they are kept and left alone.
Anything else in it (another file named by mistake, a hand-edited line) is refused with its
line number before a run starts: the table would have failed on it hours later, or a campaign
line been appended to an unrelated file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

from ata_companion.errors import ConfigError, not_utf8

OUTCOMES = frozenset({"allocated", "degraded", "failed"})
"""``summary.summarise``'s outcomes."""
REQUIRED: Mapping[str, tuple[type, ...]] = {
    "vehicles": (int,), "seed": (int,), "outcome": (str,), "correct": (bool,), "silent_wrong": (bool,),
    "iterations": (int,), "bound_s": (int, float), "t_allocated_s": (int, float, type(None)),
}
"""The fields of a run the campaign's table and plots read, with their JSON types."""


def read_finished(path: str | Path) -> dict[str, dict[str, Any]]:
    """The finished runs in the file, by key (a missing file: none). A torn last line is skipped."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    except UnicodeDecodeError as exc:
        raise ConfigError("--out", f"not a results file: {not_utf8(exc)}", str(path)) from None
    except OSError as exc:
        raise ConfigError("--out", f"cannot read the results file: {exc.strerror}", str(path)) from None
    finished: dict[str, dict[str, Any]] = {}
    lines = text.split("\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            summary = json.loads(line)
        except json.JSONDecodeError:
            if number == len(lines):  # no newline after it: the run was being written when killed
                continue
            raise ConfigError("--out", f"line {number} is not a JSON summary", str(path)) from None
        problem = _not_a_result(summary)
        if problem is not None:
            raise ConfigError("--out", f"line {number} is not a campaign result ({problem})", str(path))
        finished[summary["campaign"]["key"]] = summary
    return finished


def _not_a_result(summary: Any) -> str | None:
    """What makes a JSON line no campaign result, or None."""
    if not isinstance(summary, dict):
        return f"a JSON {type(summary).__name__}, not an object"
    block = summary.get("campaign")
    if not isinstance(block, dict) or not isinstance(block.get("key"), str):
        return "no campaign.key"
    for field in ("axis", "noise"):
        if not isinstance(block.get(field), str):
            return f"campaign.{field} missing or not text"
    for field, types in REQUIRED.items():
        value = summary.get(field)
        if field not in summary or not isinstance(value, types) or isinstance(value, bool) and bool not in types:
            return f"{field} missing or not {' or '.join(t.__name__ for t in types)}"
    if summary["outcome"] not in OUTCOMES:
        return f"outcome {summary['outcome']!r} is none of {', '.join(sorted(OUTCOMES))}"
    return None


class ResultsFile:
    """Appends runs to the results file, one flushed line each."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._cut_torn_line()
            self._file: IO[str] = open(self.path, "a", encoding="utf-8")
        except OSError as exc:
            raise ConfigError("--out", f"cannot write the results file: {exc.strerror}", str(path)) from None

    def append(self, summary: Mapping[str, Any]) -> None:
        self._file.write(json.dumps(summary) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def _cut_torn_line(self) -> None:
        """A last line without its newline: end it if it is whole, else cut it (a killed write)."""
        if not self.path.exists():
            return
        with open(self.path, "rb+") as file:
            data = file.read()
            if not data or data.endswith(b"\n"):
                return
            start = data.rfind(b"\n") + 1
            try:
                json.loads(data[start:])
                file.write(b"\n")
            except ValueError:
                file.truncate(start)
            file.flush()
            os.fsync(file.fileno())
