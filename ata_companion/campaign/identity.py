"""Which code a process flies: the digest every campaign run carries and is checked against.

A lockstep run is deterministic for its job and for the code that flies it. A campaign's runs
may fly in this machine's pool, in the compiled copy of the package (``native``), or on Dask
workers on other machines, each with its own install; a worker on another version of the
package would give other results, mixed into the same table without a word. So every job
carries the digest of the parent's source (every file of ``ata_companion`` and ``sitl``, as
``native`` copies them: code and data, no caches, no compiled modules), the worker compares
its own before it flies (``require``), and each result records the digest it was flown on, so
a resumed ``--out`` can say which of its runs another code flew.

The compiled copy holds the same files beside its extensions, so it has the same digest: which
of the two a worker imports is the other question ``require`` answers (``compiled_here``: the
package it imported lies in a completed build, whose modules ``native`` checked import compiled).
"""

from __future__ import annotations

import hashlib
import importlib
import socket
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import ata_companion
import sitl

PACKAGES = (Path(ata_companion.__file__).parent, Path(sitl.__file__).parent)
"""The trees a digest reads (and a build copies), from wherever this process imported them."""

BUILD_MARKER = "BUILD_COMPLETE"
"""The file ``native`` writes last into a build, beside its packages: a directory without it is
an interrupted build, never used."""

SHORT = 16
"""Hex digits of the digest a result records and a message quotes."""

BUILD_COMMAND = "ata-companion campaign --build-native"
"""Builds the compiled copy and prints where: what a Dask worker's PYTHONPATH should name."""


class CodeMismatch(RuntimeError):
    """A worker runs other code than the campaign's, or the interpreted package where ``--native`` asked for the compiled one."""


def source_files(root: Path) -> list[Path]:
    """Every file of a package tree that a digest reads: no caches, no compiled leftovers."""
    return sorted(
        path for path in root.rglob("*")
        if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".pyc", ".so", ".pyd")
    )


def files_digest(packages: Sequence[Path] = PACKAGES) -> str:
    """Every file's path (relative to its package's parent) and bytes, as a hex digest."""
    digest = hashlib.sha256()
    for root in packages:
        for path in source_files(root):
            digest.update(f"{root.name}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()


@lru_cache(maxsize=1)
def code_digest() -> str:
    """This process's own code, read once (a process does not change its code while it flies)."""
    return files_digest()


def is_compiled(module_path: str) -> bool:
    """Whether a module's file (its ``__file__``) is a compiled extension."""
    return Path(module_path).suffix in (".so", ".pyd")


def module_file(name: str) -> str:
    """Where this process imports module ``name`` from: a worker's own answer to "am I compiled?"."""
    return str(importlib.import_module(name).__file__)


def is_built(path: Path) -> bool:
    """Whether ``path`` holds a completed build (its marker written last)."""
    return (path / BUILD_MARKER).is_file()


def compiled_here() -> bool:
    """Whether this process imported the package from a completed compiled build."""
    return is_built(PACKAGES[0].parent)


def worker_identity() -> tuple[str, bool]:
    """(code digest, compiled?) of the process that calls it: what the Dask executor asks each worker."""
    return code_digest(), compiled_here()


def require(code: str, native: bool) -> None:
    """Refuse to fly a job in a process that runs other code, or interpreted code where it should be compiled."""
    mine = code_digest()
    if mine != code:
        raise CodeMismatch(f"the worker on {socket.gethostname()} runs other code (digest {mine[:SHORT]}, the "
                           f"campaign's {code[:SHORT]}): install the campaign's ata-companion on every worker")
    if native and not compiled_here():
        raise CodeMismatch(f"the worker on {socket.gethostname()} runs the interpreted package where --native asked "
                           f"for the compiled copy: start it with PYTHONPATH=$({BUILD_COMMAND})")
