"""Bad option values on every command line: one line naming the option and its value, exit 2.

Every command is called in-process, with whatever would fly, connect or build the grid
replaced by a stub that fails the test: an option that gets past its check is caught there,
at once, instead of starting a flight (or a 80 GB array) the test would wait for.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import pytest

from ata_companion.commands import campaign as campaign_command
from ata_companion.commands import run as run_command
from ata_companion.commands import trigger as trigger_command
from ata_companion.commands.main import main
from tests.missions import TINY

import sitl.__main__ as sitl_cli


class _GotThrough(AssertionError):
    """A bad option reached the part of the command that flies, connects or builds."""


def _refuse(*args: Any, **kwargs: Any) -> Any:
    raise _GotThrough("a bad option got past the checks")


async def _refuse_async(*args: Any, **kwargs: Any) -> Any:
    raise _GotThrough("a bad option got past the checks")


def _one_line_error(capsys: pytest.CaptureFixture[str], *needles: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    for needle in needles:
        assert needle in err, err
    return err


# -- trigger ---------------------------------------------------------------------------------


@pytest.fixture
def no_trigger(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(trigger_command, "setup_logging", lambda level: None)
    monkeypatch.setattr(trigger_command, "_trigger", _refuse_async)


@pytest.mark.parametrize(
    ("option", "value"),
    [("--start-in", "inf"), ("--start-in", "1e300"), ("--start-in", "1e12"), ("--start-in", "3601"), ("--start-in", "nan"),
     ("--start-in", "-1"),
     ("--wait", "nan"), ("--wait", "-5"), ("--wait", "0"), ("--wait", "inf")],
)
def test_trigger_times_must_be_finite_and_in_range(option: str, value: str, no_trigger: None,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["trigger", "--connect", "udpout:127.0.0.1:14400", "--config", str(TINY), option, value])
    assert code == 2
    _one_line_error(capsys, f"error: {option}: ", "(got ")


@pytest.mark.parametrize("start_in", ["0", "3600"])
def test_trigger_takes_a_start_in_up_to_the_limit(start_in: str, no_trigger: None) -> None:
    with pytest.raises(_GotThrough):
        main(["trigger", "--connect", "udpout:127.0.0.1:14400", "--config", str(TINY), "--start-in", start_in])


def test_trigger_start_in_stops_where_the_agents_stop_listening() -> None:
    """A t0 beyond the agents' ``max_lead_s`` is ignored by every aircraft: the trigger must refuse it."""
    from ata_companion.link.trigger import TriggerFilter

    assert trigger_command.MAX_START_IN_S == inspect.signature(TriggerFilter).parameters["max_lead_s"].default


@pytest.mark.parametrize("port", ["99999", "0"])
def test_trigger_connect_port_out_of_range_says_the_port_range(port: str, no_trigger: None,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["trigger", "--connect", f"udpout:127.0.0.1:{port}", "--config", str(TINY)]) == 2
    _one_line_error(capsys, "--connect", "1..65535", port)


# -- run -------------------------------------------------------------------------------------


@pytest.fixture
def no_flight(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(run_command, "setup_logging", lambda level: None)
    monkeypatch.setattr(run_command, "_run", _refuse_async)
    monkeypatch.setattr("ata_companion.core.machine.prepare_curves", _refuse)


@pytest.mark.parametrize(
    ("option", "value"),
    [("--setpoint-rate", "inf"), ("--setpoint-rate", "nan"), ("--setpoint-rate", "1000"), ("--setpoint-rate", "2"),
     ("--altitude-m", "nan"), ("--altitude-m", "inf"), ("--altitude-m", "1e9"), ("--altitude-m", "-100"),
     ("--altitude-m", "0"), ("--system-id", "0"), ("--system-id", "255")],
)
def test_run_numbers_are_checked_before_anything_connects(option: str, value: str, no_flight: None,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "--connect", "udpin:0.0.0.0:14540", "--radar", "udpin:0.0.0.0:14740", "--config", str(TINY),
                 option, value])
    assert code == 2
    _one_line_error(capsys, f"error: {option}: ", "(got ")


def test_run_takes_sane_numbers(no_flight: None) -> None:
    with pytest.raises(_GotThrough):
        main(["run", "--connect", "udpin:0.0.0.0:14540", "--radar", "udpin:0.0.0.0:14740", "--config", str(TINY),
              "--setpoint-rate", "100", "--altitude-m", "120", "--system-id", "254"])


def test_run_radar_url_errors_name_the_radar_option(no_flight: None, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--connect", "udpin:0.0.0.0:14540", "--radar", "udpin:0.0.0.0:70000", "--config", str(TINY)]) == 2
    _one_line_error(capsys, "--radar", "1..65535")


# -- simulate --------------------------------------------------------------------------------


@pytest.fixture
def no_lockstep(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("ata_companion.commands.simulate.lockstep.simulate", _refuse)


@pytest.mark.parametrize(
    ("option", "value", "says"),
    [("--vehicles", "10000000000", "10000"), ("--vehicles", "0", "1"), ("--seed", "-1", ">= 0")],
)
def test_simulate_fleet_and_seed_are_checked_first(option: str, value: str, says: str, no_lockstep: None,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--config", str(TINY), option, value]) == 2
    err = _one_line_error(capsys, f"error: {option}: ", says, f"(got {value})")
    assert "simulation.scatter" not in err


def test_simulate_report_path_that_is_a_file_fails_before_flying(tmp_path: Path, no_lockstep: None,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    taken = tmp_path / "taken"
    taken.write_text("not a directory", encoding="utf-8")
    assert main(["simulate", "--config", str(TINY), "--report", str(taken)]) == 2
    _one_line_error(capsys, "--report: cannot create the report directory", str(taken))


# -- campaign --------------------------------------------------------------------------------


@pytest.fixture
def no_grid(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """``make_jobs`` replaced: it records what it was given and stops the command there."""
    calls: list[dict[str, Any]] = []

    def record(mission: Any, sizes: list[int], seeds: list[int], *args: Any, **kwargs: Any) -> Any:
        calls.append({"sizes": sizes, "seeds": seeds})
        raise _GotThrough("the grid was built")

    monkeypatch.setattr(campaign_command, "make_jobs", record)
    return calls


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--sizes", "10000000000"], "--sizes: 10000000000 is above 10000"),
        (["--sizes", "1-100000000"], "--sizes: 100000000 is above 10000"),
        (["--seeds", "1-100000000"], "--seeds: more than 100000 numbers"),
        (["--seeds", "1-100001"], "--seeds: more than 100000 numbers"),
        (["--sizes", "4,5", "--seeds", "1-50001", "--noise", "off"], "100002 runs, more than 100000"),
        (["--sizes", "5-1"], "--sizes: the range 5-1 is reversed"),
        (["--seeds", "5-1"], "--seeds: the range 5-1 is reversed"),
        (["--seeds", "-1"], "--seeds: expected numbers"),
        (["--jobs", "5000"], "--jobs: must be at most"),
    ],
)
def test_campaign_grid_limits_are_one_line_and_exit_2(argv: list[str], says: str, no_grid: list[dict[str, Any]],
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "--config", str(TINY), *argv]) == 2
    _one_line_error(capsys, says)
    assert no_grid == []


def test_campaign_takes_seed_0_as_simulate_does(no_grid: list[dict[str, Any]]) -> None:
    with pytest.raises(_GotThrough):
        main(["campaign", "--config", str(TINY), "--sizes", "4", "--seeds", "0-2"])
    assert no_grid == [{"sizes": [4], "seeds": [0, 1, 2]}]


def test_campaign_report_path_that_is_a_file_fails_before_any_run(tmp_path: Path, no_grid: list[dict[str, Any]],
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    taken = tmp_path / "taken"
    taken.write_text("not a directory", encoding="utf-8")
    assert main(["campaign", "--config", str(TINY), "--sizes", "4", "--seeds", "1", "--report", str(taken)]) == 2
    _one_line_error(capsys, "--report: cannot create the report directory", str(taken))


# -- export ----------------------------------------------------------------------------------


def test_export_refuses_to_overwrite_its_mission(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "mission.yaml"
    config.write_text(TINY.read_text(encoding="utf-8"), encoding="utf-8")
    before = config.read_text(encoding="utf-8")
    for out in (str(config), str(tmp_path / "." / "mission.yaml")):
        assert main(["export", "--config", str(config), "--format", "yaml", "--out", out]) == 2
        _one_line_error(capsys, "--out", "mission file itself")
    assert config.read_text(encoding="utf-8") == before


@pytest.mark.parametrize(("fmt", "name"), [("kml", "out.plan"), ("plan", "out.kml"), ("geojson", "out.yaml")])
def test_export_refuses_an_extension_of_another_format(fmt: str, name: str, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / name
    assert main(["export", "--config", str(TINY), "--format", fmt, "--out", str(out)]) == 2
    _one_line_error(capsys, "--out", f"a {fmt} export", name)
    assert not out.exists()


@pytest.mark.parametrize(("fmt", "name"), [("kml", "out.kml"), ("kml", "out"), ("geojson", "out.json"), ("yaml", "out.yml")])
def test_export_writes_to_a_matching_extension_or_none(fmt: str, name: str, tmp_path: Path) -> None:
    out = tmp_path / name
    assert main(["export", "--config", str(TINY), "--format", fmt, "--out", str(out)]) == 0
    assert out.stat().st_size > 0


# -- --sitl ----------------------------------------------------------------------------------


@pytest.fixture
def no_demo(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("ata_companion.demo.run._Demo", _refuse)


@pytest.mark.parametrize(
    ("option", "value"),
    [("--tick-hz", "1e9"), ("--tick-hz", "nan"), ("--start-in", "1e12"), ("--start-in", "inf"),
     ("--setpoint-rate", "inf"), ("--setpoint-rate", "nan"), ("--seed", "-1")],
)
def test_sitl_demo_numbers_are_checked_before_any_process(option: str, value: str, tmp_path: Path, no_demo: None,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["--sitl", "--config", str(TINY), "--vehicles", "2", "--report", str(tmp_path / "report"), option, value])
    assert code == 2
    _one_line_error(capsys, f"error: {option}: ", "(got ")


# -- ata-sitl --------------------------------------------------------------------------------


@pytest.fixture
def no_server(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sitl_cli, "SitlServer", _refuse)


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--seed", "-1"], "--seed: must be >= 0"),
        (["--speedup", "abc"], "argument --speedup: invalid speed-up value: 'abc'"),
        (["--wind", "a,b"], "argument --wind: invalid wind value: 'a,b'"),
        (["--wind", "nan,0"], "argument --wind: must be finite"),
        (["--fail", "x@3"], "argument --fail: invalid failure value: 'x@3'"),
        (["--loss", "abc"], "argument --loss: invalid probability value: 'abc'"),
        (["--tick-hz", "1e9"], "argument --tick-hz: must be 1..1000 Hz"),
        (["--tick-hz", "0"], "argument --tick-hz: must be 1..1000 Hz"),
        (["--gust-sigma", "inf"], "argument --gust-sigma: must be a finite number >= 0"),
    ],
)
def test_ata_sitl_errors_name_the_option(argv: list[str], says: str, no_server: None,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert sitl_cli.main(["--config", str(TINY), *argv]) == 2
    _one_line_error(capsys, says)


def test_the_type_functions_have_names_argparse_can_show() -> None:
    parser = sitl_cli.build_parser()
    named = {action.dest: action.type.__name__ for action in parser._actions if callable(action.type)}
    assert not [name for name in named.values() if name.startswith("_")], named
