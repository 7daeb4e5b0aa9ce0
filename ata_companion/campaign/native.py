"""A compiled copy of the package for campaigns: the same source, built by mypyc.

A lockstep run's cost is each machine's own Python work per control period, spread thin over
the core (the curve tracking, locating fixes and contacts on the curve, the gap filters, the
wind estimate; no entry of a profile above 6 %). mypyc compiles those same source files to C
extensions, so the algorithm is not written twice and a compiled run gives the same records,
bit for bit (``benchmarks/bench_native.py`` checks it run for run and measures the speed-up).
The airframe keeps the interpreted source; this is a campaign's tool (``campaign --native``).

The build is a whole copy of the ``ata_companion`` and ``sitl`` packages (sources, data, and
the compiled modules beside their sources) under the user's cache directory, named by a digest
of every file it was copied from, the modules compiled, the optimisation level and the Python
it was built for. A source edited after a build has another digest, so a stale build is never
used: the next campaign builds afresh (about a minute of one core). Processes started with the
build first on ``sys.path`` (the spawn start method, so nothing interpreted is inherited)
import the compiled package; the parent keeps the modules it has already imported.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from collections.abc import Callable, Sequence
from pathlib import Path

from ata_companion.campaign.identity import BUILD_MARKER, PACKAGES, files_digest, is_built, is_compiled, source_files

COMPILED_MODULES = (
    "ata_companion/core/allocation.py",
    "ata_companion/core/altitude.py",
    "ata_companion/core/config.py",
    "ata_companion/core/curve.py",
    "ata_companion/core/dubins.py",
    "ata_companion/core/geometry.py",
    "ata_companion/core/guidance.py",
    "ata_companion/core/machine.py",
    "ata_companion/core/plan.py",
    "ata_companion/core/spacing.py",
    "ata_companion/core/station.py",
    "ata_companion/core/types.py",
    "ata_companion/core/watch.py",
    "ata_companion/driver.py",
)
"""What each control period runs: the core and the driver. The harness, the world and the
records stay interpreted (compiling them gained nothing measurable, and mypyc binds a keyword
argument that shares a positional-only parameter's name differently, which ``records.record``
relies on)."""

OPT_LEVEL = 3
"""mypyc's C optimisation level (``MYPYC_OPT_LEVEL``); 0 builds in half the time, runs slower."""

LOG_LINES = 20
"""How much of a failed build's output an error quotes."""


class NativeBuildError(RuntimeError):
    """The compiled copy could not be built (no mypy, no C compiler, a type error): says which."""


def cache_root() -> Path:
    """``$ATA_NATIVE_CACHE``, else ``$XDG_CACHE_HOME/ata-companion/native`` (``~/.cache`` by default)."""
    explicit = os.environ.get("ATA_NATIVE_CACHE")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ata-companion" / "native"


def source_digest(modules: Sequence[str] = COMPILED_MODULES, opt_level: int = OPT_LEVEL,
                  packages: Sequence[Path] = PACKAGES) -> str:
    """What a build is made of, as a hex digest: every copied file's path and bytes (``identity``), and how it is built."""
    settings = f"{sys.version}\0{sysconfig.get_platform()}\0{opt_level}\0{','.join(modules)}\0"
    return hashlib.sha256(settings.encode() + files_digest(packages).encode()).hexdigest()


def build_path(modules: Sequence[str] = COMPILED_MODULES, opt_level: int = OPT_LEVEL, root: Path | None = None) -> Path:
    """Where the build of this source goes (whether or not it exists yet)."""
    return _path_for(source_digest(modules, opt_level), root)


def _path_for(digest: str, root: Path | None) -> Path:
    return (root or cache_root()) / f"{sys.implementation.cache_tag}-{digest[:20]}"


def child_environment() -> dict[str, str]:
    """This process's environment for a child whose path is set explicitly: no ``PYTHONPATH`` to override it."""
    return {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}


def ensure_built(modules: Sequence[str] = COMPILED_MODULES, opt_level: int = OPT_LEVEL, root: Path | None = None,
                 say: Callable[[str], None] = lambda message: None) -> Path:
    """The build of the source this process runs: the cached one, or a new one built now."""
    digest = source_digest(modules, opt_level)
    final = _path_for(digest, root)
    if is_built(final):
        return final
    if importlib.util.find_spec("mypyc") is None:
        raise NativeBuildError("the compiled build needs mypyc: pip install 'ata-companion[native]' (it comes with mypy)")
    final.parent.mkdir(parents=True, exist_ok=True)
    work = final.parent / f".{final.name}.{os.getpid()}"
    shutil.rmtree(work, ignore_errors=True)
    try:
        copy_sources(work)
        say(f"native: compiling {len(modules)} modules with mypyc (opt level {opt_level}) into {final}")
        _compile(work, modules, opt_level)
        shutil.rmtree(work / "build", ignore_errors=True)
        (work / BUILD_MARKER).write_text(f"{digest}\n")
        try:
            os.replace(work, final)
        except OSError:  # another campaign finished the same build first: keep that one
            if not is_built(final):
                raise
    finally:
        shutil.rmtree(work, ignore_errors=True)
    _check_compiled(final, modules)
    return final


def copy_sources(destination: Path) -> list[Path]:
    """Copy every package a build holds into ``destination`` (links followed): the files the digest reads."""
    copies = []
    for package in PACKAGES:
        copy = destination / package.name
        for path in source_files(package):
            target = copy / path.relative_to(package)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
        copies.append(copy)
    return copies


def _compile(work: Path, modules: Sequence[str], opt_level: int) -> None:
    command = [sys.executable, "-m", "mypyc", "--ignore-missing-imports", "--follow-imports=silent", *modules]
    env = {**child_environment(), "MYPYC_OPT_LEVEL": str(opt_level)}
    done = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-LOG_LINES:])
        raise NativeBuildError(f"mypyc failed (exit {done.returncode}); its last lines:\n{tail}")


def _check_compiled(path: Path, modules: Sequence[str]) -> None:
    """A fresh process with the build first on its path imports the compiled modules, or the build is refused."""
    names = [module.removesuffix(".py").replace("/", ".") for module in modules]
    probe = f"import importlib, sys; sys.path.insert(0, {str(path)!r}); " \
            f"print('\\n'.join(importlib.import_module(n).__file__ for n in {names!r}))"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=False,
                          env=child_environment())
    files = done.stdout.split()
    if done.returncode != 0 or len(files) != len(names) or not all(is_compiled(f) for f in files):
        raise NativeBuildError(f"the build in {path} does not import as compiled modules: {(done.stdout + done.stderr).strip()[-500:]}")
