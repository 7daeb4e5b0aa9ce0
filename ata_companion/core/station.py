"""Where a subtask's train lines up on its trajectory: common to its members, from the plan alone.

On station the members of a subtask fly as a train, ``gap_m`` apart, at v_f. Which point of
the trajectory the train's head passes when is the members' common choice, so it must come
from what they all know: the mission, the curve plan, n and the allocation. A train anchored
anywhere (the trajectory's reference point at the end of the check, say) makes each member
arrive up to half a lap from its slot and line up at the few m/s its speed margin leaves:
on the built-in mission the last aircraft took 290 s from the check's end to its slot.

So every member predicts, for every member of its subtask, where and when it will join the
trajectory, the way the machine flies it: at the decision each aircraft sits in the middle
of its slot on Q_k (the phase steering puts it there), at arc (i + 1/2) L_k / n for curve
index i; it turns round onto Q'_k and flies it at v_f until the check ends; then it flies
``guidance.entry_path`` onto the trajectory at v_f. The predicted joins, moved back along the
trajectory at the train's speed to the end of the check, are points on a circle; the train
takes them in their order along the trajectory (the member with the widest gap ahead leads)
and its phase is the one that minimises the longest catch-up, with the speed margins up and
down the aircraft has. Every member evaluates the same arithmetic on the same numbers, so
the choice is bit-identical fleet-wide; what each aircraft actually flies differs from the
prediction only by its own offset in its slot and tracking, which its slot speed then takes up.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from ata_companion.core import guidance
from ata_companion.core.config import MissionSpec
from ata_companion.core.curve import ClosedCurve


@dataclass(frozen=True, slots=True)
class Train:
    """A subtask's train: ``positions[rank]`` is that member's place in it (0 leads)."""

    phase_m: float
    """Arc length on the trajectory of the head's slot at ``t_start_s``."""
    gap_m: float
    positions: tuple[int, ...]
    t_start_s: float
    speed_m_s: float

    def slot_s(self, curve: ClosedCurve, rank: int, t_s: float) -> float:
        """Arc length of ``rank``'s slot at ``t_s``."""
        start = self.phase_m - self.positions[rank] * self.gap_m
        return curve.wrap_s(start + self.speed_m_s * (t_s - self.t_start_s))


@lru_cache(maxsize=64)
def plan_train(
    spec: MissionSpec,
    curve: ClosedCurve,
    grown: ClosedCurve,
    station: ClosedCurve,
    first_index: int,
    members: int,
    n: int,
    gap_m: float,
    t_check_s: float,
    t_end_s: float,
    turn_radius_m: float,
) -> Train:
    """The train of the ``members`` aircraft with curve indices ``first_index`` ... (see the module)."""
    v_f = spec.vehicle.cruise_speed_m_s
    slot_m = curve.length_m / n
    back_projected: list[float] = []
    for index in range(first_index, first_index + members):
        start = curve.point_at((index + 0.5) * slot_m)
        turn = guidance.entry_path(grown, start, turn_radius_m, spec.area_m)
        on_grown_s, _ = grown.locate(turn.end.x_m, turn.end.y_m)
        flown_m = max(0.0, v_f * (t_end_s - t_check_s) - turn.length_m)
        leave = grown.point_at(on_grown_s + flown_m)
        join = guidance.entry_path(station, leave, turn_radius_m, spec.area_m)
        join_s, _ = station.locate(join.end.x_m, join.end.y_m)
        back_projected.append(station.wrap_s(join_s - join.length_m))  # join time - t_end = length / v_f
    return _fit(spec, station, back_projected, gap_m, t_end_s)


def _fit(spec: MissionSpec, station: ClosedCurve, joins_m: list[float], gap_m: float, t_start_s: float) -> Train:
    """Order the members along the trajectory and choose the phase of the shortest catch-up."""
    v_f = spec.vehicle.cruise_speed_m_s
    members = len(joins_m)
    length_m = station.length_m
    order = sorted(range(members), key=lambda r: (joins_m[r], r))
    # The head: the member with the widest gap ahead of it, the others behind it in turn.
    widest, head = -1.0, order[0]
    for k, rank in enumerate(order):
        ahead = (joins_m[order[(k + 1) % members]] - joins_m[rank]) % length_m if members > 1 else length_m
        if ahead > widest + 1e-9:
            widest, head = ahead, rank
    positions = [0] * members
    head_k = order.index(head)
    for p in range(members):
        positions[order[(head_k - p) % members]] = p
    # The phase that zeroes member r's error is c_r = join_r + p_r gap (unwrapped about the head's).
    head_s = joins_m[head]
    zeros = []
    for rank in range(members):
        behind_m = (head_s - joins_m[rank]) % length_m
        zeros.append(head_s - behind_m + positions[rank] * gap_m)
    vehicle = spec.vehicle
    up_m_s = max(0.1, vehicle.max_speed_m_s - v_f)
    down_m_s = max(0.1, v_f - vehicle.min_speed_m_s)
    low, high = min(zeros), max(zeros)
    # Members whose zero is below the phase catch up (slot ahead), those above wait: equal times.
    phase_m = (low * down_m_s + high * up_m_s) / (up_m_s + down_m_s)
    return Train(station.wrap_s(phase_m), gap_m, tuple(positions), t_start_s, v_f)
