"""``ata-companion campaign``: the axes, the resumable results file, the bounds, the table,
the command line, and the Dask executor giving the local executor's results run for run."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import pickle
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from ata_companion.campaign import identity, native, plots, table
from ata_companion.campaign.axes import parse_axes, parse_numbers
from ata_companion.campaign.executors import DaskExecutor, Finished, LocalExecutor
from ata_companion.campaign.jobs import Job, make_jobs, run_job, run_key
from ata_companion.campaign.progress import CampaignProgress, format_duration
from ata_companion.campaign.runner import run_campaign
from ata_companion.campaign.stats import rate
from ata_companion.campaign.store import ResultsFile, read_finished
from ata_companion.commands.main import main
from ata_companion.commands.common import load_with_overrides
from ata_companion.errors import ConfigError
from ata_companion.mission import Mission, parse_mission
from ata_companion.summary import phase_times
from tests.missions import TINY

# -- axes ---------------------------------------------------------------------------------


def test_axes_are_comma_separated_and_profiles_joined_by_plus() -> None:
    axes = parse_axes("none, sensors,wind,sensors + wind,lost@polish,all")
    assert [a.name for a in axes] == ["none", "sensors", "wind", "sensors+wind", "lost@polish", "all"]
    assert axes[0].faults.names == ()
    assert axes[3].faults.names == ("sensors", "wind")
    assert axes[3].faults.gps_sigma_m == 1.5 and axes[3].faults.wind_speed_m_s == 5.0
    assert axes[4].faults.lost_phase == "polish"


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("link", "only on the MAVLink path"),
        ("sensors+link30", "only on the MAVLink path"),
        ("sensor", "did you mean 'sensors'"),
        ("lost@nowhere", "unknown fault profile 'lost@nowhere'"),
        ("none+wind", "'none' stands alone"),
        ("none,,wind", "empty fault axis"),
        ("sensors+", "empty fault axis"),
        ("wind,wind", "listed twice"),
    ],
)
def test_a_bad_axis_is_a_config_error_naming_faults(text: str, says: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse_axes(text)
    assert caught.value.key_path == "--faults"
    assert says in str(caught.value)


def test_numbers_take_ranges_and_lists_once_each() -> None:
    assert parse_numbers("1-3,7, 2", "--seeds") == [1, 2, 3, 7]
    for bad in ("", "a-b", "0-3", "-1"):
        with pytest.raises(ConfigError, match="--seeds"):
            parse_numbers(bad, "--seeds")


# -- Clopper-Pearson ------------------------------------------------------------------------


def test_none_in_100_is_at_most_3_percent() -> None:
    r = rate(0, 100)
    assert r.lower == 0.0
    assert r.upper == pytest.approx(1.0 - 0.05 ** (1 / 100), abs=1e-12)
    assert table.percent(r.upper) == "3.0 %"
    assert rate(100, 100).lower == pytest.approx(0.05 ** (1 / 100), abs=1e-12)


@pytest.mark.parametrize(
    ("k", "n", "lower", "upper"),
    # scipy.stats.beta.ppf(0.05, k, n - k + 1) and beta.ppf(0.95, k + 1, n - k)
    [(5, 20, 0.10408083591013609, 0.4555824040017489), (1, 10, 0.005116196891823701, 0.39416330243650466),
     (97, 100, 0.92428920625017, 0.9917741708923473), (3, 1000, 0.0008181753982218001, 0.007735244718479458)],
)
def test_bounds_match_the_beta_quantiles(k: int, n: int, lower: float, upper: float) -> None:
    r = rate(k, n)
    assert (r.lower, r.upper) == (pytest.approx(lower, abs=1e-9), pytest.approx(upper, abs=1e-9))


def test_no_runs_no_bounds_and_impossible_counts_refused() -> None:
    assert math.isnan(rate(0, 0).upper)
    with pytest.raises(ValueError):
        rate(3, 2)


# -- the table ------------------------------------------------------------------------------


def synthetic(n: int, seed: int, kind: str, *, axis: str = "none", noise: str = "off") -> dict[str, Any]:
    """A run's summary as a campaign line, of one of ``table.CATEGORIES``."""
    allocated = kind in ("first_curve", "after_retry", "silent_wrong")
    t = 1000.0 + seed if allocated else None
    return {
        "vehicles": n, "seed": seed, "faults": [] if axis == "none" else axis.split("+"),
        "outcome": "allocated" if allocated else kind, "reason": None if allocated else "x",
        "correct": kind in ("first_curve", "after_retry"), "silent_wrong": kind == "silent_wrong",
        "iterations": 2 if kind == "after_retry" else 1, "min_iterations": 1,
        "t_allocated_s": t, "bound_s": 10_000.0, "wall_s": 1.0,
        "phases": [{"transit": 0.0, "spacing": 100.0, "polish": 300.0, "to_subtask": 900.0, "on_station": 950.0}],
        "campaign": {"key": run_key("ab" * 32, n, seed, axis, noise == "on"), "axis": axis, "noise": noise},
    }


def test_rows_count_every_category_once() -> None:
    kinds = ["first_curve"] * 6 + ["after_retry"] * 2 + ["degraded", "failed"]
    results = [synthetic(8, s, k) for s, k in enumerate(kinds)] + [synthetic(4, 1, "first_curve", axis="wind")]
    rows = table.rows(results)
    assert [(r.axis, r.vehicles, r.runs) for r in rows] == [("none", 8, 10), ("wind", 4, 1)]
    row = rows[0]
    assert {name: row.rates[name].k for name in table.RATES} == {
        "allocated": 8, "first_curve": 6, "after_retry": 2, "degraded": 1, "failed": 1, "silent_wrong": 0}
    assert row.curves_flown_median == 1.0
    assert row.t_allocated_median_s == pytest.approx(1003.5)  # seeds 0-7 allocated
    assert row.t_allocated_max_over_bound == pytest.approx(0.1007)


def test_the_markdown_says_how_small_zero_silent_wrong_is() -> None:
    rows = table.rows([synthetic(16, s, "first_curve") for s in range(100)])
    text = table.markdown(rows)
    assert "one-sided at 95 %" in text.splitlines()[0]
    line = next(ln for ln in text.splitlines() if ln.startswith("| none |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[:5] == ["none", "off", "16", "100", "100 (100.0 %; 97.0-100.0 %)"]
    assert cells[9] == "0 (at most 3.0 %)"
    assert text.splitlines()[-1] == "0 silent wrong in 100 runs: at most 3.0 % at 95 % (one-sided Clopper-Pearson)."


def test_a_silent_wrong_run_is_shouted() -> None:
    rows = table.rows([synthetic(16, 1, "silent_wrong"), synthetic(16, 2, "first_curve")])
    text = table.markdown(rows)
    assert "**1 (50.0 %; 2.5-97.5 %) WRONG**" in text
    assert text.splitlines()[-1].startswith("**1 SILENT WRONG in 2 runs**")


def test_the_csv_has_each_rate_with_its_bounds() -> None:
    results = [synthetic(8, s, "first_curve") for s in range(19)] + [synthetic(8, 19, "failed")]
    (record,) = csv.DictReader(io.StringIO(table.csv_text(table.rows(results))))
    assert (record["faults"], record["noise"], record["vehicles"], record["runs"]) == ("none", "off", "8", "20")
    assert (record["failed"], record["failed_rate"]) == ("1", "0.050000")
    assert float(record["failed_upper95"]) == pytest.approx(rate(1, 20).upper, abs=1e-6)
    assert float(record["allocated_lower95"]) == pytest.approx(rate(19, 20).lower, abs=1e-6)
    assert record["silent_wrong_upper95"] == f"{1 - 0.05 ** (1 / 20):.6f}"
    assert record["t_allocated_median_s"] == "1009.000"


def test_phase_times_take_each_curves_first_entry() -> None:
    records = [
        {"event": "phase", "vehicle": 2, "t_s": 0.0, "iteration": 0, "new": "transit"},
        {"event": "phase", "vehicle": 1, "t_s": 0.0, "iteration": 0, "new": "transit"},
        {"event": "phase", "vehicle": 2, "t_s": 52.0, "iteration": 0, "new": "spacing"},
        {"event": "phase", "vehicle": 1, "t_s": 50.0, "iteration": 0, "new": "spacing"},
        {"event": "decision", "vehicle": 1, "t_s": 60.0, "iteration": 0},
        {"event": "phase", "vehicle": 1, "t_s": 90.0, "iteration": 1, "new": "transit"},
        {"event": "phase", "vehicle": 1, "t_s": None, "iteration": 1, "new": "spacing"},
    ]
    assert phase_times(records) == [{"transit": 0.0, "spacing": 50.0}, {"transit": 90.0}]
    summary = {"phases": phase_times(records)}
    assert plots.phase_durations_s(summary) == {"transit": 50.0, "spacing": 40.0}


# -- the results file -----------------------------------------------------------------------


def test_a_torn_last_line_is_ignored_and_cut_before_appending(tmp_path: Path) -> None:
    out = tmp_path / "runs.jsonl"
    whole = json.dumps(synthetic(4, 1, "first_curve"))
    out.write_text(whole + "\n" + whole[: len(whole) // 2], encoding="utf-8")
    assert list(read_finished(out)) == [synthetic(4, 1, "first_curve")["campaign"]["key"]]
    results = ResultsFile(out)
    results.append(synthetic(4, 2, "failed"))
    results.close()
    lines = out.read_text(encoding="utf-8").splitlines()
    assert [json.loads(ln)["seed"] for ln in lines] == [1, 2]


def test_a_whole_last_line_without_its_newline_is_kept(tmp_path: Path) -> None:
    out = tmp_path / "runs.jsonl"
    out.write_text(json.dumps(synthetic(4, 1, "first_curve")), encoding="utf-8")
    ResultsFile(out).close()
    assert out.read_text(encoding="utf-8").endswith("}\n")
    assert len(read_finished(out)) == 1


def test_a_broken_line_inside_the_file_is_a_config_error(tmp_path: Path) -> None:
    out = tmp_path / "runs.jsonl"
    out.write_text("{not json\n" + json.dumps(synthetic(4, 1, "first_curve")) + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="line 1 is not a JSON summary"):
        read_finished(out)


def _without(summary: dict[str, Any], field: str) -> dict[str, Any]:
    return {k: v for k, v in summary.items() if k != field}


@pytest.mark.parametrize(("line", "says"), [
    ('{"campaign": 5}', "line 1 is not a campaign result (no campaign.key)"),
    ('{"a": 1}', "no campaign.key"),
    ("[1, 2]", "a JSON list, not an object"),
    (json.dumps(_without(synthetic(4, 1, "first_curve"), "outcome")), "outcome missing or not str"),
    (json.dumps(_without(synthetic(4, 1, "first_curve"), "iterations")), "iterations missing or not int"),
    (json.dumps({**synthetic(4, 1, "first_curve"), "vehicles": "four"}), "vehicles missing or not int"),
    (json.dumps({**synthetic(4, 1, "first_curve"), "correct": 1}), "correct missing or not bool"),
    (json.dumps({**synthetic(4, 1, "first_curve"), "seed": True}), "seed missing or not int"),
    (json.dumps({**synthetic(4, 1, "first_curve"), "outcome": "banana"}), "outcome 'banana' is none of"),
])
def test_a_line_that_is_no_campaign_result_is_refused_with_its_line_number(tmp_path: Path, line: str, says: str) -> None:
    """Another file named by mistake or a hand-edited line: refused before a run starts (it
    ended in a KeyError or AttributeError traceback, or a line appended to the other file)."""
    out = tmp_path / "runs.jsonl"
    out.write_text(line + "\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=re.escape(says)):
        read_finished(out)


def test_a_results_file_that_is_not_text_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "pic.png"
    out.write_bytes(b"\x89PNG\r\n\x1a\n")
    with pytest.raises(ConfigError, match="not UTF-8 text \\(byte 0x89 at offset 0\\)"):
        read_finished(out)


class FakeExecutor:
    """Flies nothing: hands each job a synthetic summary, and remembers which jobs it got."""

    description = "a fake"

    def __init__(self) -> None:
        self.flown: list[str] = []

    def run_unordered(self, fn: Callable[[Any], Any], jobs: Sequence[Job]) -> Iterator[Finished]:
        for job in reversed(jobs):  # out of order, as real executors finish
            self.flown.append(job.key)
            yield Finished(job, {**synthetic(job.vehicles, job.seed, "first_curve", axis=job.axis),
                                 "campaign": job.campaign_block()})

    def close(self) -> None:
        pass


@pytest.fixture(scope="module")
def tiny_flown() -> Mission:
    return load_with_overrides(str(TINY), None)


def test_a_rerun_skips_the_finished_runs(tmp_path: Path, tiny_flown: Mission) -> None:
    out = tmp_path / "runs.jsonl"
    first = make_jobs(tiny_flown, [4], [1, 2], ["none", "wind"], (False,))
    executor = FakeExecutor()
    with_file = ResultsFile(out)
    run_campaign(first, executor, finished=read_finished(out), results_file=with_file)
    with_file.close()
    assert len(executor.flown) == 4
    # the rerun asks for more seeds; the last line was torn by a kill
    text = out.read_text(encoding="utf-8").splitlines(keepends=True)
    out.write_text("".join(text[:-1]) + text[-1][:40], encoding="utf-8")
    torn_key = json.loads(text[-1])["campaign"]["key"]
    again = make_jobs(tiny_flown, [4], [1, 2, 3], ["none", "wind"], (False,))
    executor = FakeExecutor()
    with_file = ResultsFile(out)
    outcome = run_campaign(again, executor, finished=read_finished(out), results_file=with_file)
    with_file.close()
    assert sorted(executor.flown) == sorted([torn_key, *(j.key for j in again if j.seed == 3)])
    assert [r["campaign"]["key"] for r in outcome.results] == [j.key for j in again]
    assert len(read_finished(out)) == 6


def test_a_job_carries_its_mission_and_hint_in_the_document(tiny_flown: Mission) -> None:
    hinted = load_with_overrides(str(TINY), "none")
    assert hinted.hash_hex != tiny_flown.hash_hex
    for mission in (tiny_flown, hinted):
        (job,) = make_jobs(mission, [4], [1], ["none"], (True,))
        copy = pickle.loads(pickle.dumps(job))
        parsed = parse_mission(dict(copy.document), "<elsewhere>")
        assert parsed.hash_hex == job.mission_hash
        assert parsed.spec.ata.fleet_size_hint == mission.spec.ata.fleet_size_hint
    assert hinted.spec.ata.fleet_size_hint is None and tiny_flown.spec.ata.fleet_size_hint == 4


def test_a_worker_on_other_code_refuses_the_job_before_it_flies(tiny_flown: Mission) -> None:
    """A run flown on other code would be mixed into the table without a word: it is refused instead."""
    (job,) = make_jobs(tiny_flown, [4], [1], ["none"], (False,))
    assert job.code == identity.code_digest() and job.campaign_block()["code"] == job.code[:identity.SHORT]
    with pytest.raises(identity.CodeMismatch, match=r"runs other code \(digest [0-9a-f]{16}, the campaign's 0{16}\)"):
        run_job(dataclasses.replace(job, code="0" * 64))
    with pytest.raises(identity.CodeMismatch, match=r"interpreted package where --native asked.*--build-native"):
        run_job(dataclasses.replace(job, native=True))  # this process runs the source, not a build


def test_the_code_digest_reads_every_file_of_both_packages(tmp_path: Path) -> None:
    packages = native.copy_sources(tmp_path)
    assert identity.files_digest(packages) == identity.code_digest()  # a copy is the same code
    station = packages[1] / "world.py"
    station.write_text(station.read_text() + "# edited\n")
    assert identity.files_digest(packages) != identity.code_digest()


# -- progress -------------------------------------------------------------------------------


def test_progress_lines_when_not_a_terminal() -> None:
    stream = io.StringIO()
    progress = CampaignProgress(3, [synthetic(4, 1, "failed")], stream)
    progress.start("a fake")
    progress.finished(synthetic(4, 2, "first_curve"))
    progress.finished(synthetic(4, 3, "silent_wrong"))
    lines = stream.getvalue().splitlines()
    assert lines[0] == "campaign: 3 runs on a fake, 1 already in --out"
    assert lines[1].startswith("campaign: 2/3 runs, 1 failed, 0 silent wrong, ETA ")
    assert "n=4 seed=2 faults=none noise=off ok curves=1" in lines[1]
    assert lines[2].startswith("campaign: 3/3 runs, 1 failed, 1 silent wrong, ETA 0 s | ")
    assert "SILENT WRONG" in lines[2]
    assert [format_duration(s) for s in (45.0, 720.0, 12_600.0)] == ["45 s", "12 min", "3.5 h"]


# -- the command line -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--faults", "sensors,link"], "--faults: link faults exist only on the MAVLink path"),
        (["--sizes", "4,x"], "--sizes: expected numbers"),
        (["--scheduler", "not an address"], "--scheduler: expected a scheduler address"),
        (["--jobs", "0"], "--jobs: must be at least 1"),
    ],
)
def test_mistakes_are_one_line_and_exit_2(argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["campaign", "--config", str(TINY), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err


def test_a_campaign_writes_its_file_and_report_and_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, report = tmp_path / "runs.jsonl", tmp_path / "report"
    argv = ["campaign", "--config", str(TINY), "--sizes", "4", "--seeds", "1", "--noise", "off", "--jobs", "1",
            "--out", str(out), "--report", str(report)]
    assert main(argv) == 0
    first = capsys.readouterr()
    assert "| none | off | 4 | 1 | 1 (100.0 %; 5.0-100.0 %) |" in first.out
    (line,) = out.read_text(encoding="utf-8").splitlines()
    summary = json.loads(line)
    assert (summary["vehicles"], summary["seed"], summary["faults"], summary["outcome"]) == (4, 1, [], "allocated")
    assert summary["phases"][0]["transit"] == 0.0 and "on_station" in summary["phases"][0]
    assert sorted(p.name for p in report.iterdir()) == sorted(
        ["table.md", "table.csv", "runs.jsonl", *plots.FILES])
    assert all((report / name).stat().st_size > 10_000 for name in plots.FILES)
    assert summary["campaign"]["code"] == identity.code_digest()[:identity.SHORT]
    assert main(argv) == 0  # everything is in --out: nothing flies
    second = capsys.readouterr()
    assert "1 runs on 1 local process, 1 already in --out" in second.err
    assert "1/1 runs" not in second.err and "other code" not in second.err
    assert second.out == first.out
    summary["campaign"]["code"] = "0123456789abcdef"  # as if an earlier version had flown it
    out.write_text(json.dumps(summary) + "\n", encoding="utf-8")
    assert main(argv) == 0
    third = capsys.readouterr()
    assert "1 of the 1 runs already in --out were flown by other code" in third.err
    assert "1 by 0123456789abcdef" in third.err and "1/1 runs" not in third.err


def test_abandon_stops_a_run_in_flight_instead_of_waiting() -> None:
    """Ctrl-C: the pool's workers are stopped, not waited for (a large fleet flies for minutes)."""
    executor = LocalExecutor(1)
    start_s = time.monotonic()
    threading.Timer(1.0, executor.abandon).start()
    (end,) = list(executor.run_unordered(time.sleep, [120.0]))
    assert end.error is not None
    assert time.monotonic() - start_s < 60.0


# -- Dask -----------------------------------------------------------------------------------


def test_dask_workers_on_other_code_or_interpreted_under_native_refuse_the_campaign(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    def no_local_build(**_: object) -> Path:
        raise AssertionError("--native with --scheduler builds nothing here: each worker runs its own build")

    monkeypatch.setattr(native, "ensure_built", no_local_build)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://", dashboard_address=None) as cluster:
        with pytest.raises(ConfigError, match=r"1 of 1 Dask workers run other code than this campaign \(0{16}\)"):
            DaskExecutor(cluster.scheduler_address, code="0" * 64)
        DaskExecutor(cluster.scheduler_address).close()  # the same code, interpreted: accepted
        code = main(["campaign", "--native", "--scheduler", cluster.scheduler_address, "--config", str(TINY),
                     "--sizes", "4", "--seeds", "1", "--noise", "off"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "--native: 1 of 1 Dask workers run the interpreted package" in err
    assert "PYTHONPATH=$(ata-companion campaign --build-native) dask worker" in err


@pytest.mark.slow
def test_dask_gives_the_local_results_run_for_run(tiny_flown: Mission) -> None:
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    jobs = make_jobs(tiny_flown, [4], [1, 2], ["none", "clock"], (False,))[:3]  # ~3 s each
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        executor = DaskExecutor(cluster.scheduler_address)
        try:
            on_dask = run_campaign(jobs, executor)
        finally:
            executor.close()
    local = LocalExecutor(2)
    try:
        here = run_campaign(jobs, local)
    finally:
        local.close()
    assert on_dask.errors == [] and here.errors == [] and len(here.results) == len(jobs) == 3

    def without_wall(summary: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in summary.items() if k != "wall_s"}

    assert [without_wall(s) for s in on_dask.results] == [without_wall(s) for s in here.results]


@pytest.mark.slow
def test_a_killed_campaign_stops_its_workers(tmp_path: Path) -> None:
    """SIGTERM ends the campaign as Ctrl-C does: its pool's workers go too, none left flying."""
    children_of = Path("/proc/self/task")
    if not children_of.exists():
        pytest.skip("needs /proc to find the workers")
    out = tmp_path / "runs.jsonl"
    campaign = subprocess.Popen(
        [sys.executable, "-m", "ata_companion", "campaign", "--config", str(TINY), "--sizes", "4",
         "--seeds", "1-400", "--noise", "off", "--jobs", "2", "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120.0
    while not (out.exists() and out.read_text().count("\n") >= 2) and time.monotonic() < deadline:
        time.sleep(0.2)
    workers = [int(pid) for task in Path(f"/proc/{campaign.pid}/task").iterdir()
               for pid in (task / "children").read_text().split()]
    assert len(workers) == 2
    campaign.terminate()
    assert campaign.wait(timeout=60) == 143
    still = [pid for pid in workers if Path(f"/proc/{pid}").exists()
             and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()]
    assert still == []
