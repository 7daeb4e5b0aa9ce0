"""Mission time, phase by phase: each common window against what the fleet actually needed.

    python benchmarks/bench_mission_time.py [--config FILE] [--vehicles 32] [--seeds 1-20]
                                            [--faults none] [--fleet-size-hint N|none]
                                            [--noise] [--cluster EAST,NORTH,SIDE]
                                            [--planning-wind M_S] [--jobs 2]

Flies lockstep runs and prints, per seed, for the curve the fleet allocated on:

- transit: the window (t_spacing - t_k) and the last arrival on Q_k (every aircraft within
  ``ON_CURVE_M`` of it from then on to the end of the window);
- spacing: the window, when the bang-bang law had settled (every gap, from the true
  positions, within 5 % of L_k / n from then on to the window's end), and that settling time
  over T*, the centralised
  minimum: speeds in [v_f, k_up v_f], a free lattice phase, from the arc positions at the
  start of Step 3: T* = range_i(i d_n - s_i) / ((k_up - 1) v_f) with the aircraft in their
  order along the curve (which no law reorders), whatever the aircraft numbered 0;
- polish: the window, when every gap was within ``POLISH_SETTLED_M`` of d_n for good, and
  the largest gap error left at the decision (e_dec, m);
- check: the turn-round window (t_count - t_check) and the last decided aircraft's arrival on
  Q'_k, then the count window (t_end - t_count);
- station: the last aircraft's time from t_end to its slot, and the total: when the last
  aircraft was in its slot (``t_on_station_s`` of an allocated run; a degraded one has none).

The summary lines give medians and 90th percentiles, beside the paper's windows for the
same curve (Lemma 1 on the area's diagonal, Lemma 2, and Step 4's (L' + 4 pi r_w + d_s) / v_f).
``--cluster`` starts the whole fleet in a square of SIDE metres centred at (EAST, NORTH) about
the mission's origin (``simulation.scatter`` replaced, the minimum separation cut to fit): the
fleet arrives on Q_k in one bunch, Lemma 2's worst case, which the optimistic first flight of a
curve is not sized for.
Runs on the code it is run with, so ``PYTHONPATH=<other checkout>`` measures another version.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ata_companion import lockstep
from ata_companion.campaign.axes import parse_numbers
from ata_companion.core import plan
from ata_companion.core.config import MissionSpec
from ata_companion.errors import ConfigError
from ata_companion.mission import Mission, load_mission
from sitl.faults import parse_faults

ON_CURVE_M = 10.0
"""An aircraft has arrived on a curve once it stays this close to it."""

SPACING_SETTLED_FRACTION = 0.05
"""The bang-bang law has settled when every gap stays within this share of d_n."""

POLISH_SETTLED_M = 0.5
"""The polish has done its work when every gap stays within this of d_n."""

RECORD_PERIOD_S = 1.0


@dataclass(frozen=True)
class Job:
    config: str | None
    vehicles: int
    seed: int
    faults: str
    hint: str | None
    noise: bool | None
    cluster: tuple[float, float, float] | None = None
    planning_wind_m_s: float | None = None


CLUSTER_PACKING = 0.25
"""A clustered start's minimum separation fills at most this share of its square with discs."""


def _mission(job: Job) -> Mission:
    mission = load_mission(job.config)
    if job.cluster is not None:
        east_m, north_m, side_m = job.cluster
        half_m = side_m / 2.0
        simulation = dict(mission.document.get("simulation") or {})
        simulation["scatter"] = {"enu_m": [[east_m - half_m, north_m - half_m], [east_m + half_m, north_m - half_m],
                                           [east_m + half_m, north_m + half_m], [east_m - half_m, north_m + half_m]]}
        separation_m = 2.0 * math.sqrt(CLUSTER_PACKING * side_m**2 / (math.pi * job.vehicles))
        simulation["min_separation_m"] = min(float(simulation.get("min_separation_m", 0.0)), separation_m)
        mission = dataclasses.replace(mission, document={**mission.document, "simulation": simulation})
    ata = mission.spec.ata
    if job.hint is not None:
        ata = dataclasses.replace(ata, fleet_size_hint=None if job.hint == "none" else int(job.hint))
    if job.planning_wind_m_s is not None:
        ata = dataclasses.replace(ata, planning_wind_m_s=job.planning_wind_m_s)
    return dataclasses.replace(mission, spec=dataclasses.replace(mission.spec, ata=ata))


def _settled_from_s(t_s: np.ndarray, error: np.ndarray, limit: float, start_s: float, end_s: float) -> float | None:
    """First time in [start, end) from which ``error`` (max over the fleet) stays <= ``limit``."""
    inside = (t_s >= start_s) & (t_s < end_s)
    times, errors = t_s[inside], error[inside]
    bad = np.nonzero(~(errors <= limit))[0]
    if len(bad) == 0:
        return float(times[0]) if len(times) else None
    last_bad = bad[-1]
    return float(times[last_bad + 1]) if last_bad + 1 < len(times) else None


def _arrival_s(run: lockstep.Run, curve: Any, start_s: float, end_s: float, members: np.ndarray | None = None) -> float | None:
    """When the last aircraft (of ``members``) arrived on ``curve`` for good, within [start, end)."""
    t_s, xy = run.track_t_s, run.track_xy_m
    inside = (t_s >= start_s) & (t_s < end_s)
    times, points = t_s[inside], xy[inside]
    if not len(times):
        return None
    chosen = range(points.shape[1]) if members is None else np.nonzero(members)[0]
    last = start_s
    for i in chosen:
        _, cross = curve.locate_many(points[:, i, 0].tolist(), points[:, i, 1].tolist())
        off = np.nonzero(np.abs(np.array(cross)) > ON_CURVE_M)[0]
        if len(off) and off[-1] + 1 >= len(times):
            return None
        if len(off):
            last = max(last, float(times[off[-1] + 1]))
    return last


def t_star_s(spec: MissionSpec, curve: Any, xy: np.ndarray) -> float:
    """The centralised minimum time to equal spacing from positions ``xy`` on ``curve``."""
    s_m, _ = curve.locate_many(xy[:, 0].tolist(), xy[:, 1].tolist())
    s_sorted = np.sort(np.array(s_m))
    n = len(s_sorted)
    d_n = curve.length_m / n
    offsets = np.arange(n) * d_n - s_sorted
    vehicle = spec.vehicle
    return float(np.ptp(offsets)) / ((vehicle.speed_up_factor - 1.0) * vehicle.cruise_speed_m_s)


def paper_windows_s(spec: MissionSpec, length_m: float) -> dict[str, float]:
    """Lemma 1 (area diagonal), Lemma 2 and Step 4's count, as the paper writes them."""
    v_f = spec.vehicle.cruise_speed_m_s
    w_max = spec.vehicle.max_yaw_rate_rad_s
    r_w = v_f / w_max
    grown_m = plan.grown_for(spec, length_m).length_m
    return {
        "transit": 4.0 * math.pi / w_max + spec.area_diagonal_m / v_f,
        "spacing": length_m / ((spec.vehicle.speed_up_factor - 1.0) * v_f),
        "check": (grown_m + 4.0 * math.pi * r_w + spec.sensors.radar_range_m) / v_f,
    }


def measure(job: Job) -> dict[str, Any]:
    """One run, reduced to the table's figures."""
    mission = _mission(job)
    spec = mission.spec
    run = lockstep.simulate(mission, job.vehicles, job.seed, faults=parse_faults(job.faults), noise=job.noise,
                            record_period_s=RECORD_PERIOD_S)
    summary = run.summary
    row: dict[str, Any] = {"seed": job.seed, "outcome": summary["outcome"], "correct": summary["correct"],
                           "iterations": summary["iterations"], "t_on_station_s": summary["t_on_station_s"],
                           "t_allocated_s": summary["t_allocated_s"], "bound_s": summary["bound_s"]}
    phases = summary["phases"]
    if not phases:
        return row
    k = len(phases) - 1
    times = phases[k]
    length_m = _curve_length_m(run, k)
    curve = plan.curve_for(spec, length_m)
    row["length_m"] = curve.length_m
    t_k, t_spacing, t_polish = times.get("transit"), times.get("spacing"), times.get("polish")
    t_check = min((times[p] for p in ("check_grown", "check_hold") if p in times), default=None)
    t_end = _check_end_s(run, spec, k, length_m)
    row["paper"] = paper_windows_s(spec, length_m)
    if None in (t_k, t_spacing, t_polish, t_check):
        return row
    arrived = _arrival_s(run, curve, t_k, t_spacing, _alive_at(run, t_spacing))
    row["transit"] = (t_spacing - t_k, None if arrived is None else arrived - t_k)
    alive = _alive_at(run, t_check)
    d_n = curve.length_m / int(alive.sum())
    worst = _true_gap_error_m(run, curve, alive, t_spacing, t_check)
    settled = _settled_from_s(run.track_t_s, worst, SPACING_SETTLED_FRACTION * d_n, t_spacing, t_polish)
    start = int(np.searchsorted(run.track_t_s, t_spacing))
    star = t_star_s(spec, curve, run.track_xy_m[start])
    row["spacing"] = (t_polish - t_spacing, None if settled is None else settled - t_spacing, star)
    polished = _settled_from_s(run.track_t_s, worst, POLISH_SETTLED_M, t_polish, t_check)
    before = np.nonzero((run.track_t_s < t_check) & np.isfinite(worst))[0]
    at_decision = float(worst[before[-1]]) if len(before) else None
    row["polish"] = (t_check - t_polish, None if polished is None else polished - t_polish, at_decision)
    if t_end is not None:
        t_count = t_end[1]
        grown = plan.grown_for(spec, length_m)
        decided = _decided(run, k)
        reached = _arrival_s(run, grown, t_check, t_end[0], decided) if decided.any() else None
        row["check"] = (t_count - t_check, None if reached is None else reached - t_check, t_end[0] - t_count)
        arrivals = [rec["t_s"] for rec in run.events
                    if rec["event"] == "phase" and rec["iteration"] == k and rec["new"] == "on_station"]
        if len(arrivals) == summary["n_alive"]:
            row["station"] = max(arrivals) - t_end[0]
            row["last_on_station_s"] = max(arrivals)
    return row


def _true_gap_error_m(run: lockstep.Run, curve: Any, alive: np.ndarray, start_s: float, end_s: float) -> np.ndarray:
    """Per recorded sample, the largest |gap - L / n| along ``curve`` from the true positions (inf outside [start, end)).

    From the world's tracks, not the aircraft's radar: under sensor noise the measured gaps
    never settle to a metre, the spacing does.
    """
    worst = np.full(len(run.track_t_s), np.inf)
    members = np.nonzero(alive)[0]
    length_m = curve.length_m
    for k in np.nonzero((run.track_t_s >= start_s) & (run.track_t_s < end_s))[0]:
        xy = run.track_xy_m[k][members]
        s_m, _ = curve.locate_many(xy[:, 0].tolist(), xy[:, 1].tolist())
        ordered = np.sort(np.array(s_m))
        gaps = np.diff(np.concatenate([ordered, [ordered[0] + length_m]]))
        worst[k] = float(np.max(np.abs(gaps - length_m / len(members))))
    return worst


def _alive_at(run: lockstep.Run, t_s: float) -> np.ndarray:
    """Aircraft still in the world at ``t_s`` (a lost one leaves it)."""
    lost = {rec["vehicle"] for rec in run.summary["lost"] if rec["t_s"] <= t_s}
    return np.array([i + 1 not in lost for i in range(run.track_xy_m.shape[1])])


def _curve_length_m(run: lockstep.Run, k: int) -> float:
    """The requested length of curve k, as its transit record states it ("... L = 2700 m")."""
    rec = next(r for r in run.events if r["event"] == "phase" and r["iteration"] == k and r["new"] == "transit")
    return float(rec["reason"].split("L = ")[1].split(" m")[0])


def _check_end_s(run: lockstep.Run, spec: MissionSpec, k: int, length_m: float) -> tuple[float, float] | None:
    """(t_end, t_count) of curve k's check: its records' time, and the count start of its plan."""
    ends = [rec["t_s"] for rec in run.events if rec["event"] == "check" and rec["iteration"] == k and not rec.get("recheck")]
    decisions = [rec["t_s"] for rec in run.events if rec["event"] == "decision" and rec["iteration"] == k]
    if not ends or not decisions:
        return None
    nominal = plan.plan_iteration(spec, k, length_m, 0.0)
    return min(ends), min(decisions) + nominal.t_count_s - nominal.t_check_s


def _decided(run: lockstep.Run, k: int) -> np.ndarray:
    decided = np.zeros(run.track_xy_m.shape[1], dtype=bool)
    for rec in run.events:
        if rec["event"] == "decision" and rec["iteration"] == k and not rec["abstained"]:
            decided[rec["vehicle"] - 1] = True
    return decided


def _fmt(value: float | None, width: int = 6, decimals: int = 0) -> str:
    return f"{'-':>{width}}" if value is None else f"{value:>{width}.{decimals}f}"


DECIMALS = {"e_dec": 2}


def _quantiles(values: list[float]) -> tuple[float | None, float | None]:
    """(median, 90th percentile, nearest rank) of the finite values."""
    finite = sorted(v for v in values if v is not None and math.isfinite(v))
    if not finite:
        return None, None
    return statistics.median(finite), finite[min(len(finite) - 1, math.ceil(0.9 * len(finite)) - 1)]


COLUMNS = (
    ("transit", 0, "T_t"), ("transit", 1, "arrive"),
    ("spacing", 0, "T_sp"), ("spacing", 1, "settle"), ("spacing", 2, "T*"),
    ("polish", 0, "T_pol"), ("polish", 1, "polish"), ("polish", 2, "e_dec"),
    ("check", 0, "T_turn"), ("check", 1, "turned"), ("check", 2, "T_cnt"),
    ("station", None, "slot"),
)


def _value(row: dict[str, Any], phase: str, index: int | None) -> float | None:
    entry = row.get(phase)
    if entry is None:
        return None
    return entry if index is None else entry[index]


def print_table(rows: list[dict[str, Any]]) -> None:
    header = " ".join(f"{name:>6}" for _, _, name in COLUMNS)
    print(f"{'seed':>4} {'outcome':>9} {'k':>2} {header} {'settle/T*':>9} {'on stn':>7} {'t_alloc':>7}")
    for row in rows:
        cells = " ".join(_fmt(_value(row, phase, index), decimals=DECIMALS.get(name, 0)) for phase, index, name in COLUMNS)
        spacing = row.get("spacing")
        ratio = None if not spacing or spacing[1] is None or not spacing[2] else spacing[1] / spacing[2]
        ratio_text = f"{ratio:>9.2f}" if ratio is not None else f"{'-':>9}"
        print(f"{row['seed']:>4} {row['outcome']:>9} {row['iterations']:>2} {cells} {ratio_text} "
              f"{_fmt(row.get('last_on_station_s'), 7)} {_fmt(row['t_allocated_s'], 7)}")
    for label, pick in (("median", 0), ("p90", 1)):
        cells = " ".join(_fmt(_quantiles([_value(r, p, i) for r in rows])[pick], decimals=DECIMALS.get(name, 0))
                         for p, i, name in COLUMNS)
        ratios = [r["spacing"][1] / r["spacing"][2] for r in rows
                  if r.get("spacing") and r["spacing"][1] is not None and r["spacing"][2]]
        ratio = _quantiles(ratios)[pick]
        ratio_text = f"{ratio:>9.2f}" if ratio is not None else f"{'-':>9}"
        on_station = _quantiles([r.get("last_on_station_s") for r in rows])[pick]
        allocated = _quantiles([r["t_allocated_s"] for r in rows])[pick]
        print(f"{label:>4} {'':>9} {'':>2} {cells} {ratio_text} {_fmt(on_station, 7)} {_fmt(allocated, 7)}")
    stations = [r.get("last_on_station_s") for r in rows]
    correct = sum(1 for r in rows if r["correct"])
    within = sum(1 for r in rows if r["t_allocated_s"] is not None and r["t_allocated_s"] <= r["bound_s"])
    print(f"allocated correctly: {correct}/{len(rows)}; t_allocated_s <= bound (6): {within}/{len(rows)}; "
          f"last aircraft on station (median, p90): {_fmt(_quantiles(stations)[0], 0)} s, {_fmt(_quantiles(stations)[1], 0)} s")
    paper = next((r["paper"] for r in rows if "paper" in r), None)
    if paper:
        print("the paper's windows on this curve: " + ", ".join(f"{k} {v:.0f} s" for k, v in paper.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=None, help="mission file (default: the built-in mission)")
    parser.add_argument("--vehicles", type=int, default=32)
    parser.add_argument("--seeds", default="1-20", help="a range 1-20 or a list 1,3,5")
    parser.add_argument("--faults", default="none", help="fault profiles, as the campaign's axis (none: clean)")
    parser.add_argument("--fleet-size-hint", default=None, help="override ata.fleet_size_hint (none: no hint)")
    parser.add_argument("--noise", action="store_true", default=None, help="the mission's sensor noise on")
    parser.add_argument("--cluster", default=None, metavar="EAST,NORTH,SIDE",
                        help="start the fleet in a square of SIDE m at (EAST, NORTH) m about the origin")
    parser.add_argument("--planning-wind", type=float, default=None, metavar="M_S",
                        help="override ata.planning_wind_m_s, the wind the spacing windows are planned for")
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    cluster = None
    if args.cluster is not None:
        try:
            east_m, north_m, side_m = (float(v) for v in args.cluster.split(","))
        except ValueError:
            parser.error(f"--cluster takes EAST,NORTH,SIDE in metres, got {args.cluster!r}")
        if not side_m > 0.0:
            parser.error(f"--cluster: SIDE must be positive, got {side_m:g}")
        cluster = (east_m, north_m, side_m)
    faults = "" if args.faults == "none" else args.faults.replace("+", ",")
    try:
        seeds = parse_numbers(args.seeds, "--seeds")
    except ConfigError as exc:
        parser.error(str(exc))
    jobs = [Job(args.config, args.vehicles, seed, faults, args.fleet_size_hint, args.noise, cluster, args.planning_wind) for seed in seeds]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        rows = list(pool.map(measure, jobs))
    where = ""
    if args.planning_wind is not None:
        where += f", windows planned for {args.planning_wind:g} m/s of wind"
    if cluster is not None:
        where += f", starting in a {cluster[2]:g} m square at ({cluster[0]:g}, {cluster[1]:g}) m"
    print(f"{args.config or 'built-in mission'}, n = {args.vehicles}, faults {args.faults}, seeds {args.seeds}{where}; "
          "seconds, on the curve allocated on (k = curves flown)")
    print_table(rows)


if __name__ == "__main__":
    main()
