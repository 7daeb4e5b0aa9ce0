"""The faults real flights have (docs/faults.md): each profile's meaning, and what the fleet does.

Whole flights are small here (four copters, or eight fixed wings on their first feasible
curve); the campaigns that measure the rates live in ``ata-companion campaign``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import sitl.__main__ as sitl_main
from ata_companion import lockstep
from ata_companion.commands.main import main
from ata_companion.core.watch import WINDOW_S, FormationWatch
from ata_companion.errors import ConfigError
from ata_companion.mission import Mission
from sitl import config as sitl_config
from sitl.faults import PROFILES, combine, parse_faults
from sitl.server import SitlOptions, SitlServer
from tests.missions import TINY, with_ata


def test_profiles_combine_left_to_right_and_all_is_sensors_wind_clock_and_link() -> None:
    both = parse_faults("sensors,wind")
    assert both.names == ("sensors", "wind")
    assert both.radar_miss_probability == 0.10 and both.wind_speed_m_s == 5.0
    everything = parse_faults("all")
    spelled_out = parse_faults("sensors,wind,clock,link")
    assert everything.names == ("all",) and dataclasses.replace(everything, names=spelled_out.names) == spelled_out
    assert combine(PROFILES["sensors"], PROFILES["wind"]).gust_sigma_m_s == 1.5
    assert everything.any_link and everything.clock_outlier_s == 0.2 and everything.gps_outage_s == 2.0
    assert parse_faults("lost@check").lost_phase == "check"
    with pytest.raises(ValueError, match="did you mean 'sensors'"):
        parse_faults("sensor")
    with pytest.raises(ValueError, match="lost@station"):
        parse_faults("lost@parking")


def test_link_faults_exist_only_on_the_mavlink_path(tiny: Mission) -> None:
    with pytest.raises(ConfigError) as caught:
        lockstep.simulate(tiny, 4, 1, faults=parse_faults("link"))
    assert caught.value.key_path == "--faults"
    server = SitlServer(lockstep.world_mission(tiny), SitlOptions(vehicles=2, faults=parse_faults("link30")))
    assert server.companion_faults.loss_probability == 0.30 and server.radar_faults.loss_probability == 0.10
    assert 0.05 <= server.companion_faults.latency_s <= server.companion_faults.latency_s + server.companion_faults.jitter_s <= 0.2


def test_the_clock_profile_skews_each_aircraft_and_one_by_200_ms(monterey: Mission) -> None:
    world = lockstep.make_world(monterey, 16, 3, faults=parse_faults("clock"))
    offsets = world.clock_offset_s
    assert np.sum(np.abs(offsets) == 0.2) == 1
    others = offsets[np.abs(offsets) != 0.2]
    assert np.all(np.abs(others) <= 0.020) and np.std(others) > 0.005
    server = SitlServer(lockstep.world_mission(monterey), SitlOptions(vehicles=16, seed=3, faults=parse_faults("clock")))
    epochs = np.array([v.gps_epoch_us for v in server.vehicles])
    np.testing.assert_allclose((epochs - epochs.min()) / 1e6, offsets - offsets.min(), atol=1e-6)


def test_the_wind_blows_from_a_seeded_direction_at_5_m_s(monterey: Mission) -> None:
    a = lockstep.make_world(monterey, 4, 1, faults=parse_faults("wind")).wind.mean_m_s
    b = lockstep.make_world(monterey, 4, 2, faults=parse_faults("wind")).wind.mean_m_s
    assert math.hypot(*a) == pytest.approx(5.0) and math.hypot(*b) == pytest.approx(5.0)
    assert not np.allclose(a, b)


def _tiny_with_faults(directory: Path, faults: object) -> Path:
    document = yaml.safe_load(TINY.read_text(encoding="utf-8"))
    document["simulation"]["faults"] = faults
    path = directory / "tiny_faults.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    return path


def test_a_missions_own_faults_are_flown_by_every_shell_unless_the_command_line_names_others(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tiny_with_faults(tmp_path, ["lost@station"])  # seed 1 loses a member of "north"
    assert main(["simulate", "--config", str(path), "--vehicles", "4", "--seed", "1"]) == 1
    flown = capsys.readouterr()
    assert json.loads(flown.out)["outcome"] == "degraded"
    assert "flying the mission's faults (simulation.faults): lost@station" in flown.err  # said, not a surprise
    assert main(["simulate", "--config", str(path), "--vehicles", "4", "--seed", "1", "--faults", "none"]) == 0
    clean = capsys.readouterr()
    assert json.loads(clean.out)["outcome"] == "allocated" and "simulation.faults" not in clean.err
    out = tmp_path / "runs.jsonl"
    assert main(["campaign", "--config", str(path), "--sizes", "4", "--seeds", "1", "--noise", "off", "--jobs", "1",
                 "--out", str(out)]) == 0
    (row,) = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines()]
    assert (row["campaign"]["axis"], row["faults"], row["outcome"]) == ("lost@station", ["lost@station"], "degraded")
    mission = sitl_config.load_mission(path)
    assert mission.simulation.faults == "lost@station"
    for argv, names in ((["--config", str(path)], ("lost@station",)), (["--config", str(path), "--faults", "wind"], ("wind",))):
        options = sitl_main.options_from_args(sitl_main.build_parser().parse_args(argv), mission.simulation.faults)
        assert options.faults.names == names


def test_link_faults_named_by_the_mission_are_refused_in_lockstep_by_their_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tiny_with_faults(tmp_path, "sensors,link30")  # as --faults writes them
    assert sitl_config.load_mission(path).simulation.faults == "sensors,link30"  # fine through MAVLink
    for command in (["simulate"], ["campaign", "--sizes", "4", "--seeds", "1"]):
        assert main([*command, "--config", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("ata-companion: error: simulation.faults: link faults exist only on the MAVLink path"), err


def test_gps_outages_last_two_seconds_at_one_percent_a_second(monterey: Mission) -> None:
    world = lockstep.make_world(monterey, 200, 4, faults=parse_faults("sensors"))
    lost = []
    for tick in range(3000):  # 300 s at 10 Hz
        world.now_s = tick * 0.1
        lost.append(~world.fixes().valid)
    lost = np.array(lost)
    share = lost.mean()
    assert 0.01 < share < 0.03  # 1 % of seconds start a 2 s outage: about 2 % of fixes
    runs = [len(r) for column in lost.T for r in "".join("1" if x else "0" for x in column).split("0") if r]
    assert np.median(runs) == 20  # whole 2 s outages, not scattered misses


# -- the formation watch -----------------------------------------------------------------


def _scans(watch: FormationWatch, others: list[float], *, seconds: float = WINDOW_S + 1.0, miss: float = 0.0) -> None:
    rng = np.random.default_rng(0)
    for k in range(int(seconds * 10)):
        seen = [s for s in others if rng.random() >= miss]
        watch.add(0.1 * k, 0.0, seen)


def test_a_complete_formation_is_never_reported_even_with_radar_misses() -> None:
    watch = FormationWatch(1000.0, 75.0, 150.0, ahead=3, behind=3)
    _scans(watch, [75.0, 150.0, 925.0, 850.0], miss=0.10)
    assert not watch.missing().any


def test_a_hole_ahead_is_reported_once_a_window_has_seen_it() -> None:
    watch = FormationWatch(1000.0, 75.0, 150.0, ahead=3, behind=3)
    _scans(watch, [150.0, 925.0], seconds=WINDOW_S * 0.5)
    assert not watch.missing().any  # not a whole window yet
    _scans(watch, [150.0, 925.0])
    assert watch.missing().ahead == 1 and watch.missing().behind == 0


def test_a_slot_at_the_edge_of_the_radar_reach_is_not_counted_missing() -> None:
    """Station gap = half the radar's range: one hole leaves the next member at the reach's
    edge, often out of sight. The count is the slots the radar vouches for: one, not two."""
    watch = FormationWatch(2000.0, 75.0, 150.0, ahead=3, behind=0)
    _scans(watch, [])  # the member two slots ahead flies at 151 m, beyond the reach
    assert watch.missing().ahead == 1
    wide = FormationWatch(2000.0, 75.0, 400.0, ahead=None, behind=0)  # a radar that reaches 5.3 slots
    _scans(wide, [])
    assert wide.missing().ahead == 4  # slots 1-4 lie inside the reach wherever their members fly
    seen = FormationWatch(2000.0, 75.0, 400.0, ahead=None, behind=0)
    _scans(seen, [225.0])  # two empty slots, then a member in sight
    assert seen.missing().ahead == 2


def test_the_head_of_a_train_has_nobody_ahead_and_reports_no_more_than_there_are() -> None:
    head = FormationWatch(2000.0, 75.0, 150.0, ahead=0, behind=1)
    _scans(head, [])
    assert head.missing().ahead == 0 and head.missing().behind == 1  # one member, gone


def test_scans_taken_off_the_curve_are_no_evidence_of_a_hole() -> None:
    """At a corner the train overshoots, the neighbour leaves the band too: not a lost member."""
    head = FormationWatch(2000.0, 75.0, 150.0, ahead=0, behind=1)
    for k in range(int((WINDOW_S + 6.0) * 10)):
        t_s = 0.1 * k
        off = 4.0 <= t_s < 19.0  # 15 s of a 21 s flight off the curve, its follower with it
        head.add(t_s, 0.0, [] if off else [1925.0], on_curve=not off)
    assert not head.missing().any
    counted = FormationWatch(2000.0, 75.0, 150.0, ahead=0, behind=1)  # the same scans, all taken as evidence
    for k in range(int((WINDOW_S + 6.0) * 10)):
        t_s = 0.1 * k
        counted.add(t_s, 0.0, [] if 4.0 <= t_s < 19.0 else [1925.0])
    assert counted.missing().behind == 1


# -- lost aircraft, whole flights --------------------------------------------------------


@pytest.mark.slow
def test_lost_on_station_in_a_shared_subtask_is_reported_by_its_train(tiny: Mission) -> None:
    run = lockstep.simulate(tiny, 4, 1, faults=parse_faults("lost@station"))  # the seed loses a member of "north"
    summary = run.summary
    (lost,) = summary["lost"]
    lost_subtask = next(e["subtask_id"] for e in run.events if e["event"] == "assigned" and e["vehicle"] == lost["vehicle"])
    reports = [e for e in run.events if e["event"] == "member_lost"]
    assert reports and {e["subtask_id"] for e in reports} == {lost_subtask} and all(e["missing"] == 1 for e in reports)
    assert summary["outcome"] == "degraded" and summary["short"] == {lost_subtask: 1}
    assert not summary["silent_wrong"] and summary["n_alive"] == 3


@pytest.mark.slow
def test_lost_on_station_alone_is_degraded_and_listed_as_unseen(tiny: Mission) -> None:
    run = lockstep.simulate(tiny, 4, 3, faults=parse_faults("lost@station"))  # the seed loses the one of "south_east"
    summary = run.summary
    assert summary["outcome"] == "degraded" and not summary["silent_wrong"]
    assert summary["unseen_losses"] == summary["lost"] and not [e for e in run.events if e["event"] == "member_lost"]


@pytest.mark.slow
def test_lost_before_the_decisions_the_survivors_allocate_for_themselves(tiny: Mission) -> None:
    run = lockstep.simulate(tiny, 4, 2, faults=parse_faults("lost@spacing"))
    summary = run.summary
    assert summary["lost"] and summary["n_alive"] == 3
    assert summary["outcome"] == "allocated" and summary["correct"], summary
    assert summary["allocation"] == {"north": 2, "south_west": 1, "south_east": 0}


@pytest.mark.slow
@pytest.mark.parametrize("phase", ["transit", "spacing", "polish"])
@pytest.mark.parametrize("seed", [1, 3])
def test_lost_before_the_check_the_survivors_allocate_l_n_minus_1(phase: str, seed: int, tiny: Mission) -> None:
    summary = lockstep.simulate(tiny, 4, seed, faults=parse_faults(f"lost@{phase}")).summary
    (lost,) = summary["lost"]
    assert lost["phase"] == phase and summary["n_alive"] == 3
    assert summary["outcome"] == "allocated" and summary["correct"] and not summary["silent_wrong"], summary
    assert summary["allocation"] == summary["expected"] == {"north": 2, "south_west": 1, "south_east": 0}


@pytest.mark.slow
@pytest.mark.parametrize("phase", ["check", "to_subtask"])
@pytest.mark.parametrize("seed", [1, 3])
def test_lost_after_the_decisions_the_run_is_degraded_never_allocated(phase: str, seed: int, tiny: Mission) -> None:
    """The fleet decided for 4 and cannot know that 3 fly on: the run is degraded, and the loss is
    either reported by the aircraft that share its subtask (``short``) or listed as unseen."""
    run = lockstep.simulate(tiny, 4, seed, faults=parse_faults(f"lost@{phase}"))
    summary = run.summary
    (lost,) = summary["lost"]
    assert summary["outcome"] == "degraded" and not summary["silent_wrong"], summary
    assert summary["expected"] == {"north": 2, "south_west": 1, "south_east": 0}  # L(n_alive, k)
    reported = [e for e in run.events if e["event"] == "member_lost"]
    if reported:  # the lost one may go before its own assigned record: its train still misses it
        assert sum(summary["short"].values()) == 1 and summary["unseen_losses"] == []
        assert set(summary["short"]) == {e["subtask_id"] for e in reported}
    else:
        assert summary["unseen_losses"] == summary["lost"]


@pytest.mark.slow
def test_a_retrigger_after_a_loss_on_station_reallocates_to_the_survivors(tiny: Mission) -> None:
    lost_first = lockstep.simulate(tiny, 4, 3, faults=parse_faults("lost@station"))
    loss_s = lost_first.summary["lost"][0]["t_s"]
    run = lockstep.simulate(tiny, 4, 3, faults=parse_faults("lost@station"), retrigger_s=loss_s + 30.0)
    summary = run.summary
    triggers = [e for e in run.events if e["event"] == "trigger" and e["trigger_id"] == 2]
    assert sorted(e["vehicle"] for e in triggers) == sorted(v for v in (1, 2, 3, 4) if v != summary["lost"][0]["vehicle"])
    assert summary["outcome"] == "allocated" and summary["correct"], summary
    assert summary["allocation"] == {"north": 2, "south_west": 1, "south_east": 0}


@pytest.mark.slow
@pytest.mark.parametrize("profile", ["wind", "sensors", "clock"])
def test_fixed_wings_allocate_on_their_first_feasible_curve_under(profile: str, monterey: Mission) -> None:
    summary = lockstep.simulate(with_ata(monterey, fleet_size_hint=8), 8, 1, faults=parse_faults(profile)).summary
    assert summary["outcome"] == "allocated" and summary["correct"], summary
    assert summary["iterations"] == summary["min_iterations"]
