"""Where a campaign's runs go: a local process pool or a Dask cluster, behind one interface.

``Executor.run_unordered(fn, jobs)`` yields ``Finished(job, result, error)`` as each run
ends, in whatever order they end, so the caller can write a result the moment it exists (a
killed campaign loses only the runs in flight). ``fn`` and the jobs must pickle: a Dask
worker may be another machine. Either executor calls the same ``fn`` on the same jobs, and a
lockstep run is deterministic for its job, so the results are the same run for run.

``distributed`` is imported only when ``--scheduler`` asks for it (the ``dask`` extra).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import re
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from ata_companion.campaign import identity
from ata_companion.errors import ConfigError

CONNECT_TIMEOUT_S = 10.0
"""How long to wait for a Dask scheduler before saying it cannot be reached."""

ADDRESS = re.compile(r"^(?:[a-z]+://)?(?:\[[0-9a-fA-F:.]+\]|[^:/\s\[\]]+):\d{1,5}$")
"""``tcp://HOST:PORT`` (or ``HOST:PORT``, another protocol, an ``[IPv6]`` host): checked here,
because a Client given a malformed address hangs in its clean-up instead of saying so."""


@dataclass(frozen=True, slots=True)
class Finished:
    """One run that ended: its result, or the exception it raised (``result`` is then None)."""

    job: Any
    result: Any = None
    error: BaseException | None = None


class Executor(Protocol):
    """Runs jobs somewhere and yields them as they finish."""

    description: str
    """For the progress line: where the runs go (``2 local processes``, ``tcp://host:8786``)."""

    def run_unordered(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[Finished]: ...

    def close(self) -> None:
        """Release the workers once every run has been collected."""

    def abandon(self) -> None:
        """Stop now, runs in flight included (Ctrl-C): nobody is left to collect them."""


class LocalExecutor:
    """A process pool on this machine: ``--jobs`` worker processes.

    ``native``: a compiled build of the package (``campaign.native``). The workers are then
    spawned, not forked, with the build first on their ``sys.path``: spawn hands a child the
    parent's path and nothing of its imported modules, so the child imports the compiled copy.
    The parent's own path gets the entry only while the pool lives; what the parent has
    imported stays interpreted, and its later imports of ``ata_companion`` submodules follow
    the package it already holds.
    """

    def __init__(self, workers: int, native: Path | None = None) -> None:
        self.workers = max(1, workers)
        kind = "compiled " if native is not None else ""
        self.description = f"{self.workers} local {kind}process{'es' if self.workers > 1 else ''}"
        self._path_entry = str(native) if native is not None else None
        if self._path_entry is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_signals)
        else:
            sys.path.insert(0, self._path_entry)
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_signals)

    def run_unordered(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[Finished]:
        futures = {self._pool.submit(fn, job): job for job in jobs}
        try:
            for future in concurrent.futures.as_completed(futures):
                error = future.exception()
                yield Finished(futures[future], None if error else future.result(), error)
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._forget_path()

    def abandon(self) -> None:
        # The pool has no public way to stop a running task: without this, Ctrl-C would wait
        # for every run in flight (minutes on a large fleet) only to drop their results.
        for process in list(getattr(self._pool, "_processes", {}).values()):
            process.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._forget_path()

    def _forget_path(self) -> None:
        if self._path_entry is not None and self._path_entry in sys.path:
            sys.path.remove(self._path_entry)
        self._path_entry = None


def _worker_signals() -> None:
    """A worker dies on SIGTERM (``abandon``'s terminate), whatever handler a forked one inherited."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class DaskExecutor:
    """An existing Dask cluster (``dask scheduler`` + ``dask worker``s), by its scheduler's address.

    Every worker needs ata-companion installed, the same code as this process (``identity``):
    the workers connected when the campaign starts are asked which code they run, and any on
    other code (or interpreted, under ``native``) refuse the campaign before a run flies; one
    that joins later refuses each job it is handed (``jobs.run_job``), which the campaign
    reports as that run's error. The jobs carry their mission.
    """

    def __init__(self, address: str, code: str | None = None, native: bool = False) -> None:
        if not ADDRESS.match(address):
            raise ConfigError("--scheduler", "expected a scheduler address like tcp://HOST:8786", address)
        try:
            import distributed
        except ImportError:
            raise ConfigError("--scheduler", "needs the Dask client: pip install 'ata-companion[dask]'") from None
        self._distributed = distributed
        self.description = f"Dask at {address}"
        try:
            self._client = distributed.Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError("--scheduler", f"cannot reach the Dask scheduler: {exc}", address) from None
        try:
            self._check_workers(identity.code_digest() if code is None else code, native)
        except BaseException:
            self._client.close()
            raise

    def _check_workers(self, code: str, native: bool) -> None:
        try:
            identities: dict[str, tuple[str, bool]] = self._client.run(identity.worker_identity)
        except Exception as exc:  # noqa: BLE001 - a worker without the package cannot even unpickle the question
            raise ConfigError("--scheduler", f"cannot ask the Dask workers which code they run: {exc}") from None
        other = sorted(worker for worker, (digest, _) in identities.items() if digest != code)
        if other:
            named = ", ".join(f"{worker} ({identities[worker][0][:identity.SHORT]})" for worker in other[:4])
            raise ConfigError("--scheduler", f"{len(other)} of {len(identities)} Dask workers run other code than this "
                              f"campaign ({code[:identity.SHORT]}): {named}; install the same ata-companion on every worker")
        interpreted = sorted(worker for worker, (_, compiled) in identities.items() if not compiled)
        if native and interpreted:
            raise ConfigError("--native", f"{len(interpreted)} of {len(identities)} Dask workers run the interpreted "
                              f"package ({', '.join(interpreted[:4])}): start each on its own machine with "
                              f"PYTHONPATH=$({identity.BUILD_COMMAND}) dask worker ADDRESS")

    def run_unordered(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[Finished]:
        futures = [self._client.submit(fn, job, pure=False) for job in jobs]
        by_key = dict(zip((f.key for f in futures), jobs))
        try:
            for future in self._distributed.as_completed(futures, loop=self._client.loop):
                job = by_key[future.key]
                if future.status == "error":
                    yield Finished(job, None, future.exception())
                else:
                    yield Finished(job, future.result())
                future.release()
        finally:
            self._client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self._client.close()

    def abandon(self) -> None:
        self.close()  # the runs in flight were cancelled when the loop over them stopped
