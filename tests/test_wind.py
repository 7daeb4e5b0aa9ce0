"""Fixed wings in wind: the speed band they can hold, the airspeed and yaw rate that make good
the guidance's ground speed and course rate, and the fleet in the ``wind`` profile."""

from __future__ import annotations

import dataclasses
import math

import pytest

from ata_companion import lockstep
from ata_companion.core import plan
from ata_companion.core.machine import AtaMachine
from ata_companion.core.spacing import SpeedBand, held_speed_band
from ata_companion.core.types import Decision, OwnState, Setpoint
from ata_companion.mission import Mission
from sitl.faults import parse_faults


def test_the_speed_band_is_what_the_airframe_holds_at_every_heading() -> None:
    # The built-in airframe: airspeed 14-28 m/s, v_f 18, k_up 1.5.
    assert held_speed_band(18.0, 1.5, 14.0, 28.0, 0.0) == SpeedBand(18.0, 27.0)  # still air: the paper's speeds
    band = held_speed_band(18.0, 1.5, 14.0, 28.0, 5.0)
    assert band == SpeedBand(19.0, 23.0) and band.mid_m_s == 21.0  # 23 + 5 = 28 upwind, 19 - 5 = 14 downwind
    assert held_speed_band(18.0, 1.5, 14.0, 28.0, 7.0) is None  # 14 + 7 = 28 - 7: no room at all
    assert held_speed_band(25.0, 1.5, 12.0, 30.0, 6.0) is None  # v_f + w above the top airspeed: v_f not held upwind


def _first_flight(mission: Mission) -> plan.CurvePlan:
    """The first curve's plan from t0 = 0 (its optimistic first flight)."""
    first = plan.plan_iteration(mission.spec, 0, plan.first_length_m(mission.spec), 0.0, full=False)
    assert first is not None
    return first


def _fly_alone(mission: Mission, wind_m_s: tuple[float, float], seconds: float, dt_s: float = 0.1):
    """One fixed wing, no neighbours, in a steady wind: its own small world (airspeed along the
    nose as commanded, plus the wind), so the test sees the commands and their effect."""
    machine = AtaMachine(mission.spec, t0_s=0.0)
    x, y, heading = -800.0, -600.0, 0.0
    air, yaw = mission.spec.vehicle.cruise_speed_m_s, 0.0
    flown = []
    for k in range(int(seconds / dt_s)):
        t = k * dt_s
        ve, vn = air * math.cos(heading) + wind_m_s[0], air * math.sin(heading) + wind_m_s[1]
        machine.observe(OwnState(t, x, y, heading, math.hypot(ve, vn), math.atan2(vn, ve)))
        outputs = machine.step(t)
        for output in outputs:
            if isinstance(output, Setpoint):
                air, yaw = output.speed_m_s, output.yaw_rate_rad_s
        flown.append((t, machine.phase, machine.diagnostics().cross_track_m, outputs))
        x, y, heading = x + ve * dt_s, y + vn * dt_s, heading + yaw * dt_s
    return machine, flown


def test_a_fixed_wing_in_wind_holds_the_curve_through_its_corners(monterey: Mission) -> None:
    # The nose turns, the track follows at a cos(crab) / v_g of its rate: commanded as the
    # guidance's course rate, downwind corners went 4.4 m wide here.
    first = _first_flight(monterey)
    machine, flown = _fly_alone(monterey, (0.0, 5.0), first.t_check_s)
    band = machine.speed_band()
    assert band is not None and band.low_m_s == pytest.approx(19.0, abs=0.01) and band.high_m_s == pytest.approx(23.0, abs=0.01)
    # From 60 s into Step 3 (the join is over) to the decision: more than a lap of the corners.
    on_curve = [abs(cross) for t, phase, cross, _ in flown if phase in ("spacing", "polish") and t > first.t_spacing_s + 60.0]
    assert (first.t_check_s - first.t_spacing_s - 60.0) * 19.0 > first.length_m
    assert on_curve and max(on_curve) < 1.5


def test_a_wind_the_airframe_cannot_hold_makes_it_abstain_and_say_why(monterey: Mission) -> None:
    t_check_s = _first_flight(monterey).t_check_s + 3.0  # just past the first decision
    machine, flown = _fly_alone(monterey, (8.0, 0.0), t_check_s)
    assert machine.speed_band() is None
    decisions = [o for *_, outputs in flown for o in outputs if isinstance(o, Decision)]
    assert len(decisions) == 1 and decisions[0].abstained
    assert decisions[0].reason.startswith("wind 8.0 m/s: no ground speed"), decisions[0].reason
    # In a wind it can hold, the same lone aircraft abstains for what it saw instead.
    _, flown = _fly_alone(monterey, (0.0, 5.0), t_check_s)
    decisions = [o for *_, outputs in flown for o in outputs if isinstance(o, Decision)]
    assert len(decisions) == 1 and decisions[0].abstained and decisions[0].reason.startswith("no neighbour pair")


@pytest.mark.slow
def test_32_fixed_wings_in_wind_allocate_on_their_first_curve(monterey: Mission) -> None:
    # Before: every aircraft abstained on the first curve ("n unstable over the window
    # (31.63, 30.53)"), and the fleet allocated on its 4th curve at 7406 s. The windows are
    # planned for the profile's 5 m/s: planned for still air, the optimistic first flight is
    # too short for the narrower speed band and this seed flies the curve twice.
    ata = dataclasses.replace(monterey.spec.ata, planning_wind_m_s=5.0)
    windy = dataclasses.replace(monterey, spec=dataclasses.replace(monterey.spec, ata=ata))
    summary = lockstep.simulate(windy, 32, 1, faults=parse_faults("wind")).summary
    assert summary["outcome"] == "allocated" and summary["correct"], summary
    assert summary["iterations"] == summary["min_iterations"] == 1


@pytest.mark.parametrize("declared", [True, False])
def test_an_autopilot_slewing_to_a_new_airspeed_is_not_read_as_wind(monterey: Mission, declared: bool) -> None:
    """PX4 fixed wings move their airspeed setpoint at 1 m/s^2: the machine takes the airspeed it
    flies from the mission's ``vehicle.speed_slew_m_s2``, not from its last command. Read as the
    command, a 3 m/s step is a 3 m/s headwind for three seconds, which the gust filter passes on
    into the next airspeed command (32 aircraft on 2,700 m then abstained to the iteration cap)."""
    vehicle = dataclasses.replace(monterey.spec.vehicle, speed_slew_m_s2=1.0 if declared else None)
    machine = AtaMachine(dataclasses.replace(monterey.spec, vehicle=vehicle), t0_s=0.0)
    # The command in force since t = 0: 21 m/s, from 18 m/s (as ``step`` leaves it).
    machine._air_speed_m_s, machine._air_speed_t_s, machine._air_command_m_s = 18.0, 0.0, 21.0
    if declared:
        assert [machine._air_speed_at(t) for t in (0.0, 1.5, 3.0, 9.0)] == [18.0, 19.5, 21.0, 21.0]
    gusts = []
    for k in range(60):  # still air; the autopilot slews 18 -> 21 m/s at 1 m/s^2, due east
        t_s = 0.1 * k
        machine.observe(OwnState(t_s, 0.0, 0.0, 0.0, min(21.0, 18.0 + t_s), 0.0))
        gusts.append(math.hypot(*machine._gust_wind_m_s))
    if declared:
        assert max(gusts) < 1e-9
    else:
        assert max(gusts) > 1.0  # the command's airspeed read as wind: what the slew's key cures
