"""The compiled copy for campaigns (``campaign --native``): never stale, and the same results."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path
from typing import Any

import pytest

from ata_companion.campaign import identity, native
from ata_companion.campaign.executors import LocalExecutor
from ata_companion.campaign.jobs import make_jobs
from ata_companion.campaign.runner import run_campaign
from ata_companion.commands.common import load_with_overrides
from ata_companion.commands.main import main
from tests.missions import TINY

SMALL_BUILD = ("ata_companion/core/allocation.py", "ata_companion/core/watch.py")
"""Two small modules every run uses, at opt level 0: the whole mechanism in seconds of compiling."""


def test_a_build_is_named_by_every_source_file_so_an_edit_is_never_run_stale(tmp_path: Path) -> None:
    packages = native.copy_sources(tmp_path)
    before = native.source_digest(packages=packages)
    assert native.source_digest(packages=packages) == before
    assert native.source_digest(packages=packages) == native.source_digest()  # a copy is the same source
    spacing = packages[0] / "core" / "spacing.py"
    spacing.write_text(spacing.read_text() + "\n# edited\n")
    assert native.source_digest(packages=packages) != before
    data = packages[0] / "data" / "monterey_bay.yaml"  # not compiled, but flown from the build's copy
    spacing.write_text(spacing.read_text().removesuffix("\n# edited\n"))
    assert native.source_digest(packages=packages) == before
    data.write_text(data.read_text() + "\n")
    assert native.source_digest(packages=packages) != before
    assert native.source_digest(opt_level=0) != native.source_digest(opt_level=3)
    assert native.source_digest(modules=SMALL_BUILD) != native.source_digest()


def test_the_compiled_modules_type_check(tmp_path: Path) -> None:
    """mypyc compiles only what mypy accepts: a type error in the core would break ``--native``."""
    pytest.importorskip("mypy")
    done = subprocess.run(
        [sys.executable, "-m", "mypy", "--ignore-missing-imports", "--follow-imports=silent",
         "--cache-dir", str(tmp_path / "cache"), *native.COMPILED_MODULES],
        cwd=identity.PACKAGES[0].parent, capture_output=True, text=True, check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_an_interrupted_build_is_never_used(tmp_path: Path) -> None:
    path = native.build_path(SMALL_BUILD, 0, tmp_path)
    (path / "ata_companion").mkdir(parents=True)
    assert not native.is_built(path)
    (path / identity.BUILD_MARKER).write_text("x\n")
    assert native.is_built(path)


def test_build_native_prints_where_the_build_is(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """What a Dask worker's PYTHONPATH names: ``PYTHONPATH=$(ata-companion campaign --build-native)``."""
    monkeypatch.setattr(native, "ensure_built", lambda **_: tmp_path / "the-build")
    assert main(["campaign", "--build-native"]) == 0
    assert capsys.readouterr().out == f"{tmp_path / 'the-build'}\n"


def test_a_campaign_whose_build_fails_says_why_without_a_traceback(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    def no_compiler(**_: object) -> Path:
        raise native.NativeBuildError("mypyc failed (exit 1); its last lines:\nerror: command 'gcc' failed")

    monkeypatch.setattr(native, "ensure_built", no_compiler)
    code = main(["campaign", "--native", "--config", str(TINY), "--sizes", "4", "--seeds", "1", "--noise", "off"])
    err = capsys.readouterr().err
    assert code == 2 and "--native: mypyc failed" in err and "gcc" in err and "Traceback" not in err


def test_a_failed_build_says_why(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("mypyc")
    with pytest.raises(native.NativeBuildError, match="mypyc failed"):
        native.ensure_built(("ata_companion/core/no_such_module.py",), 0, tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == []  # no half-made build left behind


def _needs_a_c_compiler() -> None:
    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(compiler) is None:
        pytest.skip(f"no C compiler ({compiler}) to build the compiled copy with")


@pytest.mark.slow
def test_compiled_workers_give_the_interpreted_results_run_for_run(tmp_path: Path) -> None:
    pytest.importorskip("mypyc")
    _needs_a_c_compiler()
    build = native.ensure_built(SMALL_BUILD, 0, tmp_path)
    assert native.ensure_built(SMALL_BUILD, 0, tmp_path) == build  # cached: built once
    for module in SMALL_BUILD:
        assert list((build / module).parent.glob(Path(module).stem + ".*.so")), module
    mission = load_with_overrides(str(TINY), None)
    jobs = make_jobs(mission, [4], [1], ["none", "sensors"], (False,))
    results: list[list[dict[str, Any]]] = []
    for compiled_workers, executor in ((True, LocalExecutor(2, native=build)), (False, LocalExecutor(2))):
        try:
            outcome = run_campaign(jobs, executor)
            (where,) = list(executor.run_unordered(identity.module_file, ["ata_companion.core.allocation"]))
        finally:
            executor.close()
        assert where.error is None and where.result.endswith(".so") is compiled_workers, where
        assert outcome.errors == [] and len(outcome.results) == len(jobs)
        results.append(sorted(({k: v for k, v in s.items() if k != "wall_s"} for s in outcome.results),
                              key=lambda s: s["campaign"]["key"]))
    assert str(build) not in sys.path  # the parent's path is as it was
    compiled, interpreted = results
    assert compiled == interpreted
    assert all(s["outcome"] == "allocated" for s in compiled)


@pytest.mark.slow
def test_dask_workers_started_on_the_build_fly_a_native_campaign(tmp_path: Path) -> None:
    """The cluster path as a user starts it: a scheduler, and a worker on ``PYTHONPATH=<build>``."""
    pytest.importorskip("mypyc")
    distributed = pytest.importorskip("distributed")
    _needs_a_c_compiler()
    build = native.ensure_built(SMALL_BUILD, 0, tmp_path / "cache")
    scheduler_file = tmp_path / "scheduler.json"
    logs = (tmp_path / "scheduler.log").open("w"), (tmp_path / "worker.log").open("w")
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--scheduler-file", str(scheduler_file),
         "--port", "0", "--dashboard-address", "127.0.0.1:0", "--host", "127.0.0.1"],
        env=native.child_environment(), stdout=logs[0], stderr=subprocess.STDOUT)
    worker = None
    try:
        deadline = time.monotonic() + 60.0
        while not scheduler_file.is_file() and time.monotonic() < deadline and scheduler.poll() is None:
            time.sleep(0.2)
        assert scheduler_file.is_file(), (tmp_path / "scheduler.log").read_text()
        worker = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file", str(scheduler_file),
             "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
            env={**native.child_environment(), "PYTHONPATH": str(build)}, stdout=logs[1], stderr=subprocess.STDOUT,
            cwd=tmp_path)  # ``python -m`` puts its directory first on the path: not the source tree
        with distributed.Client(scheduler_file=str(scheduler_file), timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
            address = client.scheduler.address
            (where,) = client.run(identity.module_file, "ata_companion.core.allocation").values()
        assert where.endswith(".so") and where.startswith(str(build)), where
        out = tmp_path / "runs.jsonl"
        argv = ["campaign", "--native", "--scheduler", address, "--config", str(TINY), "--sizes", "4", "--seeds", "1",
                "--noise", "off", "--out", str(out)]
        assert main(argv) == 0
        (summary,) = [json.loads(line) for line in out.read_text().splitlines()]
        assert summary["outcome"] == "allocated" and summary["correct"]
        assert summary["campaign"]["code"] == identity.code_digest()[:identity.SHORT]
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                process.wait(timeout=30)
        for log in logs:
            log.close()
