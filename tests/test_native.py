"""The compiled copy for campaigns (``campaign --native``): never stale, and the same results."""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path
from typing import Any

import pytest

from ata_companion.campaign import native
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
        cwd=native.PACKAGES[0].parent, capture_output=True, text=True, check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_an_interrupted_build_is_never_used(tmp_path: Path) -> None:
    path = native.build_path(SMALL_BUILD, 0, tmp_path)
    (path / "ata_companion").mkdir(parents=True)
    assert not native.is_built(path)
    (path / native.COMPLETE).write_text("x\n")
    assert native.is_built(path)


def test_native_with_a_dask_scheduler_is_refused_before_anything_is_built(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["campaign", "--native", "--scheduler", "tcp://127.0.0.1:1", "--sizes", "8", "--seeds", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "--native" in err and "Dask" in err and "Traceback" not in err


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
            (where,) = list(executor.run_unordered(native.module_file, ["ata_companion.core.allocation"]))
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
