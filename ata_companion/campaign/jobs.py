"""One campaign run as a self-contained value, and the function a worker runs it with.

A ``Job`` carries the mission *document* (resolved: every referenced file already replaced by
its geometry), not a path or a loaded ``Mission``: a Dask worker on another machine has
neither the file nor the parent's objects, and a plain mapping pickles anywhere. The worker
parses it again, which validates nothing new but is cheap, and is cached per process.

Each finished run is its ``summary.json`` plus a ``campaign`` block naming the job
(``key``, the mission hash, the fleet-size hint, the fault axis, the noise setting, and the
code that flew it: ``identity``), so the results file alone says which runs are done
(``store``) and on what.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ata_companion import lockstep
from ata_companion.campaign import identity
from ata_companion.mission import Mission, parse_mission
from sitl.faults import parse_faults

NO_TRACKS_S = 1e9
"""A record period no run reaches: a campaign keeps summaries, not tracks."""


@dataclass(frozen=True, slots=True)
class Job:
    """One lockstep run of the campaign; picklable, and complete without the parent process."""

    document: Mapping[str, Any]
    """The resolved mission document flown (``Mission.document``; ``--fleet-size-hint`` is in it,
    ``commands.simulate.load_with_overrides``)."""
    source: str
    """Where the document came from: for messages only, a worker never opens it."""
    mission_hash: str
    """``Mission.hash_hex`` of ``document``: which mission, fleet-size hint included."""
    fleet_size_hint: int | None
    vehicles: int
    seed: int
    axis: str
    """The fault axis (``axes.Axis.name``): ``none`` or profiles joined by ``+``."""
    noisy: bool
    code: str
    """The campaign's code (``identity.code_digest``): a worker that runs other code refuses the job."""
    native: bool = False
    """``--native``: a worker that imports the interpreted package refuses the job."""

    @property
    def key(self) -> str:
        """What makes a run the same run: a rerun skips a finished key."""
        return run_key(self.mission_hash, self.vehicles, self.seed, self.axis, self.noisy)

    def campaign_block(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "mission_hash": self.mission_hash,
            "fleet_size_hint": self.fleet_size_hint,
            "axis": self.axis,
            "noise": "on" if self.noisy else "off",
            "code": self.code[:identity.SHORT],
        }


def run_key(mission_hash: str, vehicles: int, seed: int, axis: str, noisy: bool) -> str:
    return f"{mission_hash[:16]}/n={vehicles}/seed={seed}/faults={axis}/noise={'on' if noisy else 'off'}"


def make_jobs(mission: Mission, sizes: list[int], seeds: list[int], axes: list[str], noise: tuple[bool, ...],
              *, native: bool = False) -> list[Job]:
    """Every run of the grid, axis by axis (so a stopped campaign has whole axes done first), on this process's code."""
    code = identity.code_digest()
    return [
        Job(dict(mission.document), mission.path, mission.hash_hex, mission.spec.ata.fleet_size_hint, n, seed, axis,
            noisy, code, native)
        for axis in axes for noisy in noise for n in sizes for seed in seeds
    ]


_MISSIONS: dict[str, Mission] = {}
"""Per worker process: the missions parsed so far, by hash (a campaign flies one or two)."""


def run_job(job: Job) -> dict[str, Any]:
    """Fly one job; the summary with its ``campaign`` block. Runs in a worker process, on the job's code only."""
    identity.require(job.code, job.native)
    mission = _MISSIONS.get(job.mission_hash)
    if mission is None:
        mission = _MISSIONS.setdefault(job.mission_hash, parse_mission(dict(job.document), job.source))
    faults = parse_faults(job.axis.replace("+", ","))
    result = lockstep.simulate(mission, job.vehicles, job.seed, noise=job.noisy, faults=faults, record_period_s=NO_TRACKS_S)
    return {**result.summary, "campaign": job.campaign_block()}
