"""L(n, k): exact, deterministic, priority-ordered."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ata_companion.core.allocation import allocate
from ata_companion.core.config import Subtask

RING = ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))


def fractions(*shares: str) -> list[Subtask]:
    return [Subtask(id=f"t{i}", trajectory_m=RING, priority=i, fraction=Fraction(s)) for i, s in enumerate(shares)]


PAPER = fractions("3/8", "1/4", "1/4", "1/8")


def test_paper_scenario_32() -> None:
    assert allocate(32, PAPER).counts == (12, 8, 8, 4)


def test_paper_scenario_24() -> None:
    assert allocate(24, PAPER).counts == (9, 6, 6, 3)


def test_largest_remainder_with_priority_ties_30() -> None:
    # 11.25, 7.5, 7.5, 3.75: the .75 goes first, then the .5 tie to the higher priority.
    assert allocate(30, PAPER).counts == (11, 8, 7, 4)


def test_surplus_aircraft_get_the_null_subtask() -> None:
    tasks = fractions("1/2", "1/4")
    result = allocate(10, tasks)
    # 5 + 2.5 = 7.5 aircraft are wanted: floor(7.5) = 7 are served, the other 3 are spare.
    assert result.counts == (5, 2)
    assert result.unassigned == 3
    assert result.slot_of(9) == (None, 2)


def test_counts_with_too_few_aircraft_leave_low_priorities_unserved() -> None:
    tasks = [
        Subtask("a", RING, priority=1, count=4),
        Subtask("b", RING, priority=2, count=3),
        Subtask("c", RING, priority=3, count=2),
    ]
    assert allocate(9, tasks).counts == (4, 3, 2)
    assert allocate(6, tasks).counts == (4, 2, 0)
    assert allocate(3, tasks).counts == (3, 0, 0)
    assert allocate(12, tasks).unassigned == 3


def test_priority_not_listing_order_decides() -> None:
    tasks = [Subtask("late", RING, priority=5, count=2), Subtask("early", RING, priority=1, count=2)]
    result = allocate(3, tasks)
    assert result.order == ("early", "late")
    assert result.as_dict() == {"early": 2, "late": 1}


def test_slots_are_half_open_intervals() -> None:
    result = allocate(32, PAPER)
    assert result.boundaries() == (0, 12, 20, 28, 32)
    assert result.slot_of(11) == ("t0", 11)
    assert result.slot_of(12) == ("t1", 0)
    assert [result.slot_of(i)[0] for i in range(32)].count("t0") == 12


@given(st.integers(min_value=0, max_value=500))
def test_never_more_than_the_fleet_and_fractions_respected(n: int) -> None:
    result = allocate(n, PAPER)
    assert result.assigned == n  # the paper's fractions sum to 1
    for count, share in zip(result.counts, ("3/8", "1/4", "1/4", "1/8")):
        assert abs(count - n * Fraction(share)) < 1


def test_rejects_negative_fleet() -> None:
    with pytest.raises(ValueError):
        allocate(-1, PAPER)
