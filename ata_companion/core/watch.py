"""Is a member of my formation missing? The gap it leaves, seen on my own radar.

After the fleet has decided, it cannot know without talking that an aircraft fell out of the
sky. But the aircraft that fly in formation with it can see the hole: on station each member
of a subtask follows the one ranked before it at a known gap (the machine's train).
``FormationWatch``
compares, scan by scan, where the neighbour should be with where the radar sees one, and
reports a neighbour missing only when it is missing on most scans of a whole window (a radar
miss, a noisy range or a false track never makes a hole; a lost aircraft does).

Sans-I/O: positions along the formation's curve (arc length, the curve's direction of travel)
in, counts out.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["FormationWatch", "Missing"]

GAP_TOLERANCE = 0.5
"""A neighbour counts as present within this share of the gap of where it should be."""

MISSING_FRACTION = 0.8
"""... and as missing when absent on this share of the window's scans."""

WINDOW_S = 15.0
"""The window: ~150 radar scans, far longer than a burst of misses, far shorter than a lap."""


@dataclass(frozen=True, slots=True)
class Missing:
    """Neighbours missing ahead and behind (0: present), each a whole number of slots."""

    ahead: int = 0
    behind: int = 0

    @property
    def any(self) -> bool:
        return self.ahead > 0 or self.behind > 0


class FormationWatch:
    """Where my neighbours should be on a closed curve, against where I see them.

    ``gap_m``: the formation's spacing along the curve; ``length_m`` the curve's length;
    ``reach_m`` how far along the curve the radar can see a neighbour; ``ahead``/``behind``
    how many members fly ahead of and behind this aircraft (0: none, the head of a train has
    none ahead; None: a ring, as many as it can see), which also caps what it reports.
    """

    def __init__(
        self, length_m: float, gap_m: float, reach_m: float, *, ahead: int | None = None, behind: int | None = 0
    ) -> None:
        if not gap_m > 0.0:
            raise ValueError(f"gap_m must be > 0, got {gap_m}")
        self.length_m = length_m
        self.gap_m = gap_m
        self.reach_m = reach_m
        self.ahead = ahead
        self.behind = behind
        self._scans: deque[tuple[float, int, int]] = deque()  # (t_s, missing ahead, missing behind)

    def add(self, t_s: float, s_own_m: float, s_others_m: list[float], *, on_curve: bool = True) -> None:
        """One scan: my arc length and the others' on the formation's curve.

        ``on_curve`` False: I am off the curve myself (a corner tighter than the airframe
        turns, which the whole train overshoots one after the other). Such a scan is no
        evidence: the neighbour a gap away is most likely off it at the same corner, outside
        the band the others are taken from, and would read as a hole. Dropped; the window
        waits for scans on the curve (through MAVLink, ArduPlanes left a 2.5 km coastal
        trajectory by up to 180 m at its closing corner, and both members of a train of two
        reported the other missing while flying 87 m apart).
        """
        if not on_curve:
            return
        ahead = self._missing(min((math.fmod(s - s_own_m, self.length_m) % self.length_m for s in s_others_m),
                                  default=math.inf), self.ahead)
        behind = self._missing(min((math.fmod(s_own_m - s, self.length_m) % self.length_m for s in s_others_m),
                                   default=math.inf), self.behind)
        self._scans.append((t_s, ahead, behind))
        while self._scans and self._scans[0][0] < t_s - WINDOW_S:
            self._scans.popleft()

    def _missing(self, nearest_m: float, members: int | None) -> int:
        """Slots empty before the nearest neighbour (0 when it sits where one should be), at
        most ``members`` (None: no cap but the radar's reach).

        With nobody inside the radar's reach, only the slots the radar would have seen wherever
        in its tolerance a member flew count: a slot whose far edge lies beyond the reach may
        hold a member the radar cannot see. The station gap is half the radar's range, so the
        member two slots ahead of one hole flies at the reach's edge and is often out of sight:
        counting that slot read one loss as two (n = 32, "short of 2" in 41 of 50 runs losing
        one aircraft after the check). The count is what the radar vouches for, a lower bound.
        """
        if members == 0 or nearest_m <= (1.0 + GAP_TOLERANCE) * self.gap_m:
            return 0
        if not math.isfinite(nearest_m) or nearest_m > self.reach_m:
            seen = max(1, math.floor(self.reach_m / self.gap_m - GAP_TOLERANCE))
        else:
            seen = max(1, round(nearest_m / self.gap_m) - 1)
        return seen if members is None else min(seen, members)

    def missing(self) -> Missing:
        """What has been missing on most scans of a whole window (nothing, until a window is in)."""
        scans = self._scans
        if len(scans) < 2 or scans[-1][0] - scans[0][0] < 0.9 * WINDOW_S:
            return Missing()
        return Missing(self._persistent([a for _, a, _ in scans]), self._persistent([b for _, _, b in scans]))

    @staticmethod
    def _persistent(counts: list[int]) -> int:
        absent = sorted(c for c in counts if c > 0)
        if len(absent) < MISSING_FRACTION * len(counts):
            return 0
        return absent[len(absent) // 2]
