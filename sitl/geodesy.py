"""Local ENU metres to WGS-84 latitude/longitude and back, exact and cheap for a batch of aircraft.

The same conversion as ``pymap3d.enu2geodetic`` (tangent plane at the mission origin, then
ECEF, then geodetic), written for arrays of a few dozen points where the library's per-call
overhead would dominate the simulator's budget. ``to_enu`` is the inverse for one point (an
emulated autopilot placing a global setpoint in the world). Tests check both against pymap3d.
"""

from __future__ import annotations

import math

import numpy as np

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
_EP2 = (WGS84_A_M**2 - WGS84_B_M**2) / WGS84_B_M**2


class LocalFrame:
    """The tangent plane at a geodetic origin (degrees, metres above the ellipsoid)."""

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        self.lat_deg = lat_deg
        self.lon_deg = lon_deg
        self.alt_m = alt_m
        self._origin_ecef_m = _ecef_m(lat_deg, lon_deg, alt_m)
        self._origin_ecef = np.array(self._origin_ecef_m)
        sp, cp = math.sin(math.radians(lat_deg)), math.cos(math.radians(lat_deg))
        sl, cl = math.sin(math.radians(lon_deg)), math.cos(math.radians(lon_deg))
        # Columns: the ECEF directions of east, north, up.
        self._rotation = np.array([[-sl, -sp * cl, cp * cl], [cl, -sp * sl, cp * sl], [0.0, cp, sp]])

    def to_geodetic(
        self, east_m: np.ndarray, north_m: np.ndarray, up_m: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lat_deg, lon_deg, alt_m) of ENU points; Bowring's method, two iterations (< 1e-9 deg)."""
        enu = np.stack([np.asarray(east_m, float), np.asarray(north_m, float), np.asarray(up_m, float)])
        x, y, z = self._rotation @ enu + self._origin_ecef[:, None]
        p = np.hypot(x, y)
        lon = np.arctan2(y, x)
        theta = np.arctan2(z * WGS84_A_M, p * WGS84_B_M)
        lat = np.arctan2(z + _EP2 * WGS84_B_M * np.sin(theta) ** 3, p - WGS84_E2 * WGS84_A_M * np.cos(theta) ** 3)
        for _ in range(2):
            sin_lat = np.sin(lat)
            n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
            alt = p / np.cos(lat) - n
            lat = np.arctan2(z, p * (1.0 - WGS84_E2 * n / (n + alt)))
        sin_lat = np.sin(lat)
        n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        alt = p * np.cos(lat) + (z + WGS84_E2 * n * sin_lat) * sin_lat - n
        return np.degrees(lat), np.degrees(lon), alt

    def to_enu(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """(east_m, north_m, up_m) of one geodetic point: ECEF, then the tangent plane's axes."""
        x, y, z = _ecef_m(lat_deg, lon_deg, alt_m)
        ox, oy, oz = self._origin_ecef_m
        dx, dy, dz = x - ox, y - oy, z - oz
        r = self._rotation  # columns: east, north, up; the inverse rotation is its transpose
        return (
            float(r[0, 0] * dx + r[1, 0] * dy + r[2, 0] * dz),
            float(r[0, 1] * dx + r[1, 1] * dy + r[2, 1] * dz),
            float(r[0, 2] * dx + r[1, 2] * dy + r[2, 2] * dz),
        )


def _ecef_m(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """Geodetic (WGS-84, metres above the ellipsoid) -> earth-centred, earth-fixed metres."""
    phi, lam = math.radians(lat_deg), math.radians(lon_deg)
    sp, cp, sl, cl = math.sin(phi), math.cos(phi), math.sin(lam), math.cos(lam)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sp * sp)
    return (n + alt_m) * cp * cl, (n + alt_m) * cp * sl, (n * (1.0 - WGS84_E2) + alt_m) * sp
