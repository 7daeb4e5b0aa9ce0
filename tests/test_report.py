"""The report of a run: the animation, report.html, and ``ata-companion report DIR``.

One lockstep flight of the tiny mission (four quadrotors, one curve, about three seconds)
gives a real report to check; the rebuild test then redraws it from the run's files alone.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ata_companion import lockstep
from ata_companion.commands.main import main
from ata_companion.records import record
from ata_companion.report import write_report
from ata_companion.report.animation import MAX_FRAMES, frame_indices, write_animation
from ata_companion.report.files import EVENTS, MISSION, SUMMARY, TRACKS
from ata_companion.report.flight import phase_histories, phases_at
from ata_companion.report.map import LATITUDE_LABEL, LONGITUDE_LABEL, MapFrame, degrees_text
from ata_companion.report.timeline import milestones

RUN_FILES = (SUMMARY, EVENTS, TRACKS, MISSION)


@pytest.fixture(scope="module")
def tiny_run(tiny):
    return lockstep.simulate(tiny, 4, 1)


@pytest.fixture(scope="module")
def report_dir(tiny, tiny_run, tmp_path_factory) -> Path:
    run = tiny_run
    return write_report(tmp_path_factory.mktemp("report") / "tiny", tiny, run.summary, run.events,
                        run.track_t_s, run.track_xy_m, run.gap_error_m, run.iteration)


def test_the_animation_is_a_gif_of_the_whole_flight(report_dir: Path, tiny_run) -> None:
    with Image.open(report_dir / "flight.gif") as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == min(len(tiny_run.track_t_s), MAX_FRAMES) > 1
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"))
    assert (first != last).any(), "the aircraft moved, so the frames differ"


def test_frames_are_spread_over_the_flight_within_the_budget() -> None:
    rows = frame_indices(1474, 300)  # the built-in mission's 32 aircraft: 2947 s at 2 s
    assert len(rows) <= 300 and rows[0] == 0 and rows[-1] == 1473
    assert np.all(np.diff(rows) > 0)
    assert list(frame_indices(5, 300)) == [0, 1, 2, 3, 4]


def test_report_html_is_self_contained(report_dir: Path) -> None:
    page = (report_dir / "report.html").read_text(encoding="utf-8")
    assert "http://" not in page and "https://" not in page
    sources = re.findall(r'src="([^"]*)"', page)
    assert sources and all(s.startswith("data:") for s in sources)  # nothing to fetch at view time
    assert sum(s.startswith("data:image/gif;base64,") for s in sources) == 1  # the animation
    assert sum(s.startswith("data:image/png;base64,") for s in sources) == 5  # timeline + 4 figures
    links = re.findall(r'href="([^"]*)"', page)
    assert set(RUN_FILES) <= set(links)
    assert all((report_dir / link).is_file() for link in links)
    assert "<h2>Allocation</h2>" in page and "<h2>Phases</h2>" in page and "2/1/1" in page


def test_a_report_directory_rebuilds_from_the_run_files_alone(report_dir: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in RUN_FILES:
        shutil.copy(report_dir / name, copy / name)
    assert main(["report", str(copy)]) == 0
    for name in ("report.html", "flight.gif", "timeline.png", "fig6a_scatter.png", "fig1b_allocation.png", "gap_error.png"):
        assert (copy / name).is_file(), name
    assert (copy / "flight.gif").read_bytes() == (report_dir / "flight.gif").read_bytes()  # the same drawing


def _report_command(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "ata_companion", "report", *args], capture_output=True, text=True, timeout=120)


def test_report_of_an_empty_or_missing_directory_is_a_one_line_error(tmp_path: Path) -> None:
    for directory, needle in ((tmp_path, "summary.json: missing"), (tmp_path / "nowhere", "no such report directory")):
        result = _report_command(str(directory))
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in result.stderr, result.stderr


def test_report_without_its_mission_asks_for_config(report_dir: Path, tmp_path: Path, copters) -> None:
    for name in (SUMMARY, EVENTS, TRACKS):
        shutil.copy(report_dir / name, tmp_path / name)
    result = _report_command(str(tmp_path))
    assert result.returncode == 2 and "--config" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    wrong = _report_command(str(tmp_path), "--config", copters.path)
    assert wrong.returncode == 2 and "copter_square" in wrong.stderr and "sitl_tiny" in wrong.stderr


def test_phases_follow_the_records_and_a_shell_failure_ends_the_aircraft() -> None:
    events = [  # t0 = 0 on every clock
        record("phase", 1, 0.0, 0.0, iteration=0, old="waiting", new="transit", reason="t0"),
        record("phase", 2, 0.0, 0.0, iteration=0, old="waiting", new="transit", reason="t0"),
        record("phase", 1, 50.0, 0.0, iteration=0, old="transit", new="spacing", reason="on Q_0"),
        record("failed", 2, 20.0, 0.0, iteration=None, reason="could not take control: refused"),
        record("phase", 1, 90.0, 0.0, iteration=1, old="spacing", new="transit", reason="retry"),
    ]
    histories = phase_histories(events, 2)
    phases, iterations = phases_at(histories, np.array([-5.0, 10.0, 60.0, 100.0]))
    assert phases == [["waiting", "waiting"], ["transit", "transit"], ["spacing", "failed"], ["transit", "failed"]]
    assert iterations[:, 0].tolist() == [0, 0, 0, 1]
    entered = {(m.iteration, m.phase): (m.aircraft, m.first_t_s) for m in milestones(histories)}
    assert entered == {(0, "transit"): (2, 0.0), (0, "spacing"): (1, 50.0), (0, "failed"): (1, 20.0), (1, "transit"): (1, 90.0)}


def _fake_ffmpeg(tmp_path: Path, body: str) -> str:
    script = tmp_path / "ffmpeg"
    script.write_text(f"#!{sys.executable}\nimport sys\n{body}\n")
    script.chmod(0o755)
    return str(script)


def test_the_video_gets_every_frame_and_a_broken_ffmpeg_costs_only_the_video(tiny, tiny_run, tmp_path: Path) -> None:
    """ffmpeg need not be installed: a stand-in that stores what it is fed shows the frames
    reach it whole, and one that fails leaves the GIF and no half-written video."""
    store = _fake_ffmpeg(tmp_path, "open(sys.argv[-1], 'wb').write(sys.stdin.buffer.read())")
    args = (tiny, tiny_run.events, tiny_run.track_t_s, tiny_run.track_xy_m)
    animation = write_animation(tmp_path, *args, max_frames=10, ffmpeg=store)
    with Image.open(animation.gif) as gif:
        width, height = gif.size
    assert animation.mp4 is not None and animation.mp4.stat().st_size == 10 * width * height * 3
    broken = _fake_ffmpeg(tmp_path, "sys.stdin.buffer.read(); sys.exit('no encoder')")
    animation = write_animation(tmp_path, *args, max_frames=10, ffmpeg=broken)
    assert animation.mp4 is None and not (tmp_path / "flight.mp4").exists() and animation.gif.is_file()


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_with_ffmpeg_installed_the_report_has_an_mp4(report_dir: Path) -> None:
    video = (report_dir / "flight.mp4").read_bytes()
    assert video[4:8] == b"ftyp"  # an ISO media file


def test_the_summary_names_the_run_the_page_shows(report_dir: Path) -> None:
    summary = json.loads((report_dir / SUMMARY).read_text())
    title = re.search(r"<title>(.*)</title>", (report_dir / "report.html").read_text()).group(1)
    assert title == f"{summary['mission']}: {summary['outcome']} 2/1/1"


def test_every_phase_of_the_machine_has_its_colour() -> None:
    from ata_companion.core.machine import TRANSITIONS
    from ata_companion.report.flight import PHASE_COLOURS

    assert set(PHASE_COLOURS) == set(TRANSITIONS)  # a new phase must not be drawn in a default grey


def test_maps_are_drawn_in_degrees_at_one_ground_scale_both_ways(tiny, tiny_run) -> None:
    geo = MapFrame.of(tiny)
    lonlat = geo.lonlat([[0.0, 0.0], [1000.0, 0.0], [0.0, 1000.0], [np.nan, np.nan]])
    assert lonlat[0] == pytest.approx([tiny.origin.lon_deg, tiny.origin.lat_deg], abs=1e-12)
    east_deg, north_deg = lonlat[1, 0] - lonlat[0, 0], lonlat[2, 1] - lonlat[0, 1]
    assert east_deg == pytest.approx(north_deg * geo.aspect, rel=0.005)  # a km is a km on screen, either way
    assert np.isnan(lonlat[3]).all()  # a gap in a track stays a gap
    assert (degrees_text(-121.955, "E", "W"), degrees_text(36.79, "N", "S")) == ("121.955°W", "36.79°N")
    from ata_companion.report.animation import _Scene

    scene = _Scene(tiny, tiny_run.events, tiny_run.track_t_s, tiny_run.track_xy_m)
    (ax,) = scene.fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == (LONGITUDE_LABEL, LATITUDE_LABEL)
    assert ax.get_aspect() == pytest.approx(geo.aspect)
    assert np.allclose(scene.lonlat[0], geo.lonlat(tiny_run.track_xy_m[0]))
    (x_low, x_high), (y_low, y_high) = ax.get_xlim(), ax.get_ylim()
    assert x_low < tiny.origin.lon_deg < x_high and y_low < tiny.origin.lat_deg < y_high


def test_a_report_without_its_tracks_says_what_it_leaves_out(report_dir: Path, tmp_path: Path, capsys) -> None:
    for name in RUN_FILES:
        if name != TRACKS:
            shutil.copy(report_dir / name, tmp_path / name)
    assert main(["report", str(tmp_path)]) == 0
    assert f"no {TRACKS}" in capsys.readouterr().err and (tmp_path / "report.html").is_file()


def test_a_tracks_file_of_pickled_objects_is_refused_without_inviting_an_unsafe_load(report_dir: Path, tmp_path: Path) -> None:
    import numpy as np

    for name in RUN_FILES:
        shutil.copy(report_dir / name, tmp_path / name)
    np.savez(tmp_path / TRACKS, t_s=np.array([object()], dtype=object))
    result = _report_command(str(tmp_path))
    assert result.returncode == 2 and "pickled objects" in result.stderr and "unsafe" not in result.stderr, result.stderr
