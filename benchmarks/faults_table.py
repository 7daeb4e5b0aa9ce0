"""The README's faults table from campaign results files.

    python benchmarks/faults_table.py benchmarks/results/faults-n64.jsonl [MORE.jsonl ...]

Reads the rows ``ata-companion campaign --out FILE`` wrote and prints the table of README
"Faults": per fault axis and fleet size, how many runs allocated correctly (with the 95 %
lower bound the count shows), how many of those on the first flight of the first feasible
curve, how many were ``degraded`` (and of those, how many a member of the lost aircraft's
train reported, the rest being losses that flew a subtask alone, ``unseen_losses``), failed,
silent wrong (with its 95 % upper bound), and the times. The categories are the campaign's
own (``campaign.table.category``), so this table and ``campaign --report``'s agree run for run.

Only whole rounds are counted: a seed is kept when every fault axis in the files has a row
for it at that fleet size, so a campaign stopped mid-round does not tilt one profile's
figures (the seeds left out are printed).
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ata_companion.campaign.stats import rate
from ata_companion.campaign.table import category

AXES = ("none", "sensors", "wind", "clock", "all", "lost@transit", "lost@spacing", "lost@polish", "lost@check",
        "lost@to_subtask", "lost@station")
"""The README's order; other axes follow in the order first met."""
ALLOCATED = ("first_curve", "after_retry")


def read_rows(paths: Iterable[Path]) -> list[dict[str, Any]]:
    """Every run of the files; a key met twice keeps its last row (a run flown again)."""
    by_key: dict[str, dict[str, Any]] = {}
    for path in paths:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as exc:
                raise SystemExit(f"{path}:{number}: not a JSON line ({exc.msg})") from None
            by_key[row["campaign"]["key"]] = row
    return list(by_key.values())


def whole_rounds(rows: Sequence[Mapping[str, Any]]) -> tuple[list[Mapping[str, Any]], dict[int, list[int]]]:
    """The rows of the seeds every axis has flown at their fleet size, and the seeds left out per size."""
    axes = {row["campaign"]["axis"] for row in rows}
    seen: dict[tuple[int, int], set[str]] = {}
    for row in rows:
        seen.setdefault((row["vehicles"], row["seed"]), set()).add(row["campaign"]["axis"])
    whole = {key for key, flown in seen.items() if flown == axes}
    left: dict[int, list[int]] = {}
    for n, seed in sorted(set(seen) - whole):
        left.setdefault(n, []).append(seed)
    return [row for row in rows if (row["vehicles"], row["seed"]) in whole], left


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):.0f}" if values else "-"


def table(rows: Sequence[Mapping[str, Any]]) -> str:
    groups: dict[tuple[str, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["campaign"]["axis"], row["vehicles"]), []).append(row)
    order = {axis: i for i, axis in enumerate(AXES)}
    for axis, _ in groups:
        order.setdefault(axis, len(order))
    lines = [
        "| faults | n | runs | allocated correctly (lower bound at 95 %) | on the first flight of the first feasible curve "
        "| degraded (reported by the train) | failed | silent wrong (upper bound at 95 %) | t_allocated median (s) "
        "| on station median (s) | max t_allocated / bound (6) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for axis, n in sorted(groups, key=lambda key: (order[key[0]], key[1])):
        group = groups[(axis, n)]
        kinds = [category(row) for row in group]
        allocated = [row for row, kind in zip(group, kinds) if kind in ALLOCATED]
        degraded = [row for row, kind in zip(group, kinds) if kind == "degraded"]
        good, wrong = rate(len(allocated), len(group)), rate(kinds.count("silent_wrong"), len(group))
        ratios = [row["t_allocated_s"] / row["bound_s"] for row in allocated]
        lines.append(
            f"| {axis} | {n} | {len(group)} | {good.k} ({100 * good.lower:.1f} %) | {kinds.count('first_curve')} "
            f"| {len(degraded)} ({sum(1 for row in degraded if row['short'])}) | {kinds.count('failed')} "
            f"| {wrong.k} ({100 * wrong.upper:.1f} %) | {_median([row['t_allocated_s'] for row in allocated])} "
            f"| {_median([row['t_on_station_s'] for row in allocated if row['t_on_station_s'] is not None])} "
            f"| {f'{max(ratios):.3f}' if ratios else '-'} |"
        )
    total = rate(sum(category(row) == "silent_wrong" for row in rows), len(rows))
    failed = sum(category(row) == "failed" for row in rows)
    codes = sorted({row["campaign"].get("code", "unrecorded") for row in rows})
    lines += ["", f"{len(rows)} runs, {total.k} silent wrong (at most {100 * total.upper:.1f} % at 95 %, one-sided "
                  f"Clopper-Pearson), {failed} failed; code: {', '.join(codes)}."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path, help="campaign --out files")
    args = parser.parse_args(argv)
    rows, left = whole_rounds(read_rows(args.files))
    print(table(rows))
    for n, seeds in left.items():
        print(f"n = {n}: seeds {', '.join(map(str, seeds))} left out (not every axis flown yet)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
