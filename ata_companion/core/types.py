"""Values that cross the core's boundary: what the machine observes and what it emits.

Frames: the core works in a local East-North-Up plane, metres, with headings measured
counter-clockwise from east (the mathematical convention, so ``cos/sin`` give x/y). Only
``ata_companion.link.translate`` knows MAVLink's NED, degE7, mm and centidegrees.

Time is always an argument (``t_s``, ``now_s``): common GPS time in seconds. The core never
reads a clock, so the same machine runs under SITL speed-up, in a lockstep harness and in flight.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class OwnState:
    """The aircraft's own navigation solution (GPS position, heading, ground speed).

    ``heading_rad`` is where the nose points (the autopilot's yaw); ``course_rad`` the
    direction of the ground velocity, which differs by the crab angle in a crosswind (None
    when unknown, e.g. too slow to have one). ``speed_m_s`` is the speed over ground.
    """

    t_s: float
    x_m: float
    y_m: float
    heading_rad: float
    speed_m_s: float
    course_rad: float | None = None


@dataclass(frozen=True, slots=True)
class Contact:
    """One radar contact, relative to the observing aircraft in the ENU plane."""

    dx_m: float
    dy_m: float


@dataclass(frozen=True, slots=True)
class Contacts:
    """One radar scan: the offsets of every contact seen at ``t_s`` (possibly none).

    Two parallel tuples, not one object per contact: a dense fleet's scans hold dozens of
    contacts ten times a second, and the machine reads them only as coordinates.
    """

    t_s: float
    dx_m: tuple[float, ...] = ()
    dy_m: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if len(self.dx_m) != len(self.dy_m):
            raise ValueError(f"a scan needs as many dy_m as dx_m, got {len(self.dy_m)} and {len(self.dx_m)}")

    @classmethod
    def of(cls, t_s: float, contacts: Iterable[Contact]) -> Contacts:
        """The scan of these contacts (what a radar port assembling tracks one by one builds)."""
        tracks = tuple(contacts)
        return cls(t_s, tuple(c.dx_m for c in tracks), tuple(c.dy_m for c in tracks))

    @property
    def contacts(self) -> tuple[Contact, ...]:
        """The contacts one by one, for readers that want objects (logs, tests)."""
        return tuple(Contact(dx, dy) for dx, dy in zip(self.dx_m, self.dy_m))


@dataclass(frozen=True, slots=True)
class Setpoint:
    """Guidance output: forward speed and yaw rate, already inside the aircraft's limits."""

    t_s: float
    speed_m_s: float
    yaw_rate_rad_s: float


@dataclass(frozen=True, slots=True)
class PhaseChanged:
    """Every phase change of the machine, with the reason, in common time."""

    t_s: float
    iteration: int
    old: str
    new: str
    reason: str


@dataclass(frozen=True, slots=True)
class Decision:
    """The tentative decision at the end of a curve's measuring window (Step 3).

    ``subtask_id`` is ``None`` for the null subtask; ``abstained`` means the aircraft was not
    sure (an n estimate that was unstable, a position within the noise margin of a boundary,
    a neighbour not seen) and takes no part in this curve's allocation, which Step 4 turns
    into a common retry. ``curve_too_long`` marks an abstention because a neighbour was out
    of radar range: the one kind that a shorter curve cures.
    """

    t_s: float
    iteration: int
    abstained: bool
    reason: str
    n_estimate: int | None = None
    n_estimate_raw: float | None = None
    index_on_curve: int | None = None
    subtask_id: str | None = None
    curve_too_long: bool = False


@dataclass(frozen=True, slots=True)
class CheckResult:
    """The outcome of the equal-distance check (Step 4) or its recheck, as this aircraft sees it.

    ``next_length_m`` is set once the aircraft knows the next curve: after a failed check
    when there is nothing to recheck, and after every recheck.
    """

    t_s: float
    iteration: int
    established: bool
    counter: int
    reason: str
    recheck: bool = False
    next_length_m: float | None = None


@dataclass(frozen=True, slots=True)
class Assigned:
    """The final, committed subtask (``None`` = the null subtask: loiter clear of the others)."""

    t_s: float
    iteration: int
    subtask_id: str | None
    rank: int
    members: int
    watch_from_s: float | None = None
    """When this aircraft starts watching its subtask's train for a missing member (``MemberLost``):
    once every member can be in its slot. None: nobody to watch (a subtask of one, the null subtask)."""


@dataclass(frozen=True, slots=True)
class Failed:
    """The common "cannot allocate" outcome: every aircraft reaches it for the same reason."""

    t_s: float
    iteration: int
    reason: str


@dataclass(frozen=True, slots=True)
class MemberLost:
    """After the fleet decided, this aircraft sees a hole in its formation where a member flew.

    Nobody else may know (there is no link); the operator is told, and the run is degraded.
    ``subtask_id`` is the subtask short of ``missing`` aircraft (None: the null subtask).
    """

    t_s: float
    iteration: int
    subtask_id: str | None
    missing: int


Output = Setpoint | PhaseChanged | Decision | CheckResult | Assigned | Failed | MemberLost


@dataclass(frozen=True, slots=True)
class Pose:
    """A Dubins configuration ``q = (x, y, heading)``."""

    x_m: float
    y_m: float
    heading_rad: float
