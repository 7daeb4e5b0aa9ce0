"""Time ClosedCurve.project_many: the per-aircraft, per-control-tick projection of contacts.

Run: ``python3 benchmarks/bench_curve.py``. Prints microseconds per call for a few contact
counts on a Monterey-sized curve and on a denser ~5,000-vertex curve.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ata_companion.core import geometry
from ata_companion.core.curve import ClosedCurve

AREA_M = [(-1300, -1000), (1100, -1000), (1300, -750), (1300, 1000), (-1300, 1000)]


def _time_us(fn, repeats: int) -> float:
    fn()
    best = math.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best * 1e6


def main() -> None:
    rng = np.random.default_rng(7)
    curves = {
        "monterey (2 m spacing)": geometry.largest_admissible_curve(
            AREA_M, turn_radius_m=112.0, margin_m=20.0, grow_distance_m=75.0, direction=1
        ),
        "circle r=800 m, 1 m spacing": ClosedCurve.from_polygon(geometry.circle((0.0, 0.0), 800.0), 1, spacing_m=1.0),
    }
    for name, curve in curves.items():
        print(f"{name}: {len(curve.vertices_m)} vertices, length {curve.length_m:.0f} m")
        minx, miny, maxx, maxy = curve.polygon.bounds
        for count in (1, 2, 10, 30):
            s = rng.uniform(0.0, curve.length_m, count)
            # Radar contacts of an aircraft on the curve: within ~150 m of it.
            pts = curve.points_at(s) + rng.uniform(-150.0, 150.0, (count, 2))
            xs, ys = pts[:, 0].copy(), pts[:, 1].copy()
            us = _time_us(lambda: curve.project_many(xs, ys), 2000)
            far = np.column_stack([rng.uniform(minx, maxx, count), rng.uniform(miny, maxy, count)])
            fx, fy = far[:, 0].copy(), far[:, 1].copy()
            us_far = _time_us(lambda: curve.project_many(fx, fy), 1000)
            print(f"  project_many({count:2d} points): {us:7.1f} us/call near the curve, {us_far:7.1f} anywhere inside")
        us = _time_us(lambda: curve.project(100.0, 50.0), 2000)
        print(f"  project(1 point, full frame): {us:7.1f} us/call")
        us = _time_us(lambda: curve.project_frames(xs, ys), 2000)
        print(f"  project_frames(30 points near, full frames): {us:7.1f} us/call")


if __name__ == "__main__":
    main()
