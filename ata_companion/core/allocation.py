"""The task allocation function L(n, k) of the paper's eq. (1), in exact integer arithmetic.

Every aircraft evaluates L independently from its own estimate of n; if two aircraft with the
same n could get different answers (floating-point rounding, an unordered tie) the fleet would
split wrongly without anyone noticing. So shares are ``Fraction``s, rounding is the largest
remainder method, and ties go to the higher priority (then to the subtask id), never to chance.

Rules:
- Fraction subtasks demand their share of the whole fleet, n * F_i, rounded by largest
  remainder over the fraction subtasks (so L(32, [3/8, 1/4, 1/4, 1/8]) = 12/8/8/4 and
  L(30, same) = 11/8/7/4).
- Count subtasks demand their count.
- Demands are served in priority order (lower ``priority`` first) while aircraft remain, so
  with too few aircraft the lower priorities go short or unserved.
- Aircraft left over get the null subtask (``None``).
- The common curve is cut into consecutive intervals in the same priority order, which is
  what ``slot_of`` uses to turn an aircraft's index on the curve into its subtask.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from ata_companion.core.config import Subtask


@dataclass(frozen=True, slots=True)
class Allocation:
    """The answer of L(n, .): members per subtask, in curve-interval (priority) order."""

    n: int
    order: tuple[str, ...]
    counts: tuple[int, ...]

    @property
    def assigned(self) -> int:
        return sum(self.counts)

    @property
    def unassigned(self) -> int:
        return self.n - self.assigned

    def as_dict(self) -> dict[str, int]:
        return dict(zip(self.order, self.counts, strict=True))

    def boundaries(self) -> tuple[int, ...]:
        """Cumulative indices C_0 = 0 < ... : subtask i takes curve indices [C_i, C_{i+1})."""
        out = [0]
        for count in self.counts:
            out.append(out[-1] + count)
        return tuple(out)

    def slot_of(self, index: int) -> tuple[str | None, int]:
        """The subtask of the aircraft with this index on the curve, and its rank inside it."""
        if not 0 <= index < self.n:
            raise ValueError(f"index {index} outside 0..{self.n - 1}")
        start = 0
        for subtask_id, count in zip(self.order, self.counts, strict=True):
            if index < start + count:
                return subtask_id, index - start
            start += count
        return None, index - start


def priority_order(subtasks: Sequence[Subtask]) -> tuple[Subtask, ...]:
    """Subtasks by priority, then id: the serving order and the order of curve intervals."""
    return tuple(sorted(subtasks, key=lambda s: (s.priority, s.id)))


def allocate(n: int, subtasks: Sequence[Subtask]) -> Allocation:
    """L(n, k) for every subtask k, as an ``Allocation`` in priority order."""
    if n < 0:
        raise ValueError(f"fleet size must be >= 0, got {n}")
    ordered = priority_order(subtasks)
    demands = _demands(n, ordered)
    remaining = n
    counts: list[int] = []
    for subtask in ordered:
        take = min(demands[subtask.id], remaining)
        counts.append(take)
        remaining -= take
    return Allocation(n=n, order=tuple(s.id for s in ordered), counts=tuple(counts))


def _demands(n: int, ordered: Sequence[Subtask]) -> dict[str, int]:
    demands = {s.id: s.count for s in ordered if s.count is not None}
    shared = [(s, s.fraction) for s in ordered if s.fraction is not None]
    if not shared:
        return demands
    exact = [n * fraction for _, fraction in shared]
    floors = [math.floor(q) for q in exact]
    target = math.floor(sum(exact, Fraction(0)))
    spare = target - sum(floors)
    by_remainder = sorted(range(len(shared)), key=lambda i: (-(exact[i] - floors[i]), i))
    for i in by_remainder[:spare]:
        floors[i] += 1
    demands.update({s.id: f for (s, _), f in zip(shared, floors, strict=True)})
    return demands
