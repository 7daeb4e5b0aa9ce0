"""The pure world: Dubins aircraft, wind, GPS and radar for a whole fleet, vectorised.

No I/O, no clocks, no asyncio. Time is an argument and every random draw comes from a
``numpy.random.Generator`` handed in by the caller, so a run is a function of its seed. The
UDP simulator (``sitl.server``) wraps this module, and an in-process lockstep harness may drive
it directly for Monte-Carlo runs without any MAVLink: both get the same physics.

Frames and units: a local East-North plane in metres; headings in radians counter-clockwise
from east (so ``cos``/``sin`` give x/y); yaw rate positive counter-clockwise (to the left).
MAVLink's NED and clockwise yaw are converted in ``sitl.autopilots``, nowhere here.

Interface (all arrays have one entry per aircraft, length n)::

    params = AirframeParams(min_speed_m_s, max_speed_m_s, max_yaw_rate_rad_s,
                            speed_lag_s=0.0, yaw_rate_lag_s=0.0, max_lateral_speed_m_s=0.0)
    fleet = FleetDynamics(x_m, y_m, heading_rad, speed_m_s, params)
    fleet.command(speed_m_s, yaw_rate_rad_s, lateral_speed_m_s=None)  # clamped on entry
    fleet.step(dt_s, wind_m_s=(0.0, 0.0))        # exact arc integration over dt_s
    fleet.x_m, fleet.y_m, fleet.heading_rad, fleet.speed_m_s, fleet.yaw_rate_rad_s
    fleet.alive (bool mask), fleet.fail(i)       # a failed aircraft freezes and goes silent
    fleet.grounded (bool mask), fleet.set_grounded(i, flag)  # parked: speed 0, does not move

    radar = Radar(range_m, range_sigma_m=0.0, bearing_sigma_rad=0.0, miss_probability=0.0,
                  false_tracks_per_scan=0.0, rng=None, elevation_fov_rad=math.pi)
    offsets = radar.scan(x_m, y_m, alive)        # list of (k_i, 2) arrays of (dx, dy) metres
    offsets, track_ids = radar.scan_with_ids(x_m, y_m, alive)
    tracks = radar.scan_tracks(x_m, y_m, alive, z_m=None)  # RadarTracks, flat, by observer

    gps = GpsModel(sigma_m=0.0, dropout_probability=0.0, rng=None, outage_rate_1_s=0.0, outage_s=0.0)
    x_noisy, y_noisy, valid = gps.measure(x_m, y_m, now_s=None)

    wind = WindModel(mean_m_s=(0.0, 0.0), gust_sigma_m_s=0.0, gust_time_constant_s=5.0, rng=None)
    wind_m_s = wind.sample(dt_s)                 # (east, north) m/s, mean + Ornstein-Uhlenbeck gust

    x_m, y_m, heading_rad = scatter(n, polygon_enu_m, rng, min_separation_m=0.0)

Dynamics: the paper's Dubins car, x' = v cos(theta), y' = v sin(theta), theta' = w, with
v in [v_min, v_max] (a fixed wing cannot stop: v_min > 0) and |w| <= w_max. Multirotors may
also have a body-lateral speed (``max_lateral_speed_m_s`` > 0) so world-frame velocity
setpoints can be flown; fixed wings keep it at 0. With no lag the step is exact for constant
inputs: position moves along the circular arc of radius v / w, not a straight chord. With a
first-order lag the achieved speed and yaw rate relax exponentially towards the command
(exact for the lag), and the motion over the step uses the relaxed values (first order in
dt / lag), which is all a lag model claims anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

__all__ = [
    "AirframeParams",
    "FleetDynamics",
    "GpsModel",
    "Radar",
    "RadarTracks",
    "WindModel",
    "scatter",
    "points_in_polygon",
    "FALSE_TRACK_ID_BASE",
]

_TINY_YAW_RATE_RAD_S = 1e-9
DENSE_PAIRS_MAX_AIRCRAFT = 128
FALSE_TRACK_ID_BASE = 60000
"""Radar track ids at or above this value are false tracks (clutter); true tracks are below."""


@dataclass(frozen=True, slots=True)
class AirframeParams:
    """Limits of one airframe type, shared by the whole fleet.

    ``speed_lag_s`` and ``yaw_rate_lag_s`` are first-order time constants of the autopilot's
    speed and turn loops (0 = the command is achieved at once, the pure Dubins car);
    ``speed_slew_m_s2`` the rate at which the autopilot moves its speed setpoint to a new
    command (inf: at once; PX4 fixed wings: 1 m/s^2), before that lag.
    """

    min_speed_m_s: float
    max_speed_m_s: float
    max_yaw_rate_rad_s: float
    speed_lag_s: float = 0.0
    yaw_rate_lag_s: float = 0.0
    max_lateral_speed_m_s: float = 0.0
    speed_slew_m_s2: float = math.inf

    def __post_init__(self) -> None:
        if not (0.0 <= self.min_speed_m_s <= self.max_speed_m_s):
            raise ValueError(
                f"need 0 <= min_speed_m_s <= max_speed_m_s, got {self.min_speed_m_s}, {self.max_speed_m_s}"
            )
        if not self.max_yaw_rate_rad_s > 0.0:
            raise ValueError(f"max_yaw_rate_rad_s must be > 0, got {self.max_yaw_rate_rad_s}")
        if self.speed_lag_s < 0.0 or self.yaw_rate_lag_s < 0.0 or self.max_lateral_speed_m_s < 0.0:
            raise ValueError("lags and max_lateral_speed_m_s must be >= 0")
        if not self.speed_slew_m_s2 > 0.0:
            raise ValueError(f"speed_slew_m_s2 must be > 0 (inf: none), got {self.speed_slew_m_s2}")


def _as_fleet_array(value: float | Sequence[float] | np.ndarray, n: int, name: str) -> np.ndarray:
    array = np.array(np.broadcast_to(np.asarray(value, dtype=float), (n,)), dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


class FleetDynamics:
    """The state of n Dubins aircraft and their commanded inputs, stepped together."""

    def __init__(
        self,
        x_m: Sequence[float] | np.ndarray,
        y_m: Sequence[float] | np.ndarray,
        heading_rad: Sequence[float] | np.ndarray,
        speed_m_s: float | Sequence[float] | np.ndarray,
        params: AirframeParams,
    ) -> None:
        self.params = params
        self.x_m = np.array(x_m, dtype=float)
        n = self.x_m.shape[0]
        self.y_m = _as_fleet_array(y_m, n, "y_m")
        self.heading_rad = np.mod(_as_fleet_array(heading_rad, n, "heading_rad"), 2.0 * math.pi)
        self.speed_m_s = np.clip(
            _as_fleet_array(speed_m_s, n, "speed_m_s"), params.min_speed_m_s, params.max_speed_m_s
        )
        self.yaw_rate_rad_s = np.zeros(n)
        self.lateral_speed_m_s = np.zeros(n)
        self.commanded_speed_m_s = self.speed_m_s.copy()
        self.speed_setpoint_m_s = self.speed_m_s.copy()  # the command, slewed (``speed_slew_m_s2``)
        self.commanded_yaw_rate_rad_s = np.zeros(n)
        self.commanded_lateral_speed_m_s = np.zeros(n)
        self.alive = np.ones(n, dtype=bool)
        self.grounded = np.zeros(n, dtype=bool)

    @property
    def n(self) -> int:
        return int(self.x_m.shape[0])

    def command(
        self,
        speed_m_s: float | Sequence[float] | np.ndarray,
        yaw_rate_rad_s: float | Sequence[float] | np.ndarray,
        lateral_speed_m_s: float | Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Set every aircraft's target inputs, clamped to the airframe's envelope.

        NaN in an entry keeps that aircraft's previous command, so one aircraft can be
        commanded without touching the others.
        """
        p = self.params
        for target, value, lo, hi in (
            (self.commanded_speed_m_s, speed_m_s, p.min_speed_m_s, p.max_speed_m_s),
            (self.commanded_yaw_rate_rad_s, yaw_rate_rad_s, -p.max_yaw_rate_rad_s, p.max_yaw_rate_rad_s),
            (self.commanded_lateral_speed_m_s, lateral_speed_m_s, -p.max_lateral_speed_m_s, p.max_lateral_speed_m_s),
        ):
            if value is None:
                continue
            array = np.asarray(value, dtype=float)
            if array.shape != target.shape:
                array = np.broadcast_to(array, target.shape)
            keep = np.isnan(array)
            if keep.any():
                target[:] = np.where(keep, target, np.clip(np.where(keep, 0.0, array), lo, hi))
            else:
                np.clip(array, lo, hi, out=target)

    def fail(self, i: int) -> None:
        """Aircraft i stops existing for the world: it freezes and the radar no longer sees it."""
        self.alive[i] = False

    def set_grounded(self, i: int, grounded: bool) -> None:
        """Park aircraft i on the ground (it stays put at speed 0, even a fixed wing) or release it.

        A released aircraft accelerates from rest through its speed lag (or at once without one),
        never below ``min_speed_m_s``: the launch itself is not modelled.
        """
        self.grounded[i] = grounded
        if grounded:
            self.speed_m_s[i] = 0.0
            self.speed_setpoint_m_s[i] = 0.0
            self.yaw_rate_rad_s[i] = 0.0
            self.lateral_speed_m_s[i] = 0.0

    def step(self, dt_s: float, wind_m_s: Sequence[float] | np.ndarray = (0.0, 0.0)) -> None:
        """Advance every live aircraft by ``dt_s`` seconds of simulated time."""
        if dt_s < 0.0:
            raise ValueError(f"dt_s must be >= 0, got {dt_s}")
        if dt_s == 0.0:
            return
        p = self.params
        live = self.alive & ~self.grounded
        if math.isinf(p.speed_slew_m_s2):
            self.speed_setpoint_m_s = self.commanded_speed_m_s.copy()
        else:
            step = p.speed_slew_m_s2 * dt_s
            self.speed_setpoint_m_s = np.clip(self.commanded_speed_m_s, self.speed_setpoint_m_s - step, self.speed_setpoint_m_s + step)
        self.speed_m_s = np.where(
            live,
            np.maximum(_relax(self.speed_m_s, self.speed_setpoint_m_s, dt_s, p.speed_lag_s), p.min_speed_m_s),
            np.where(self.grounded, 0.0, self.speed_m_s),
        )
        self.yaw_rate_rad_s = np.where(
            live,
            _relax(self.yaw_rate_rad_s, self.commanded_yaw_rate_rad_s, dt_s, p.yaw_rate_lag_s),
            0.0,
        )
        self.lateral_speed_m_s = np.where(
            live, _relax(self.lateral_speed_m_s, self.commanded_lateral_speed_m_s, dt_s, p.speed_lag_s), 0.0
        )
        w = self.yaw_rate_rad_s
        h0 = self.heading_rad
        dh = w * dt_s
        # S = integral of cos(h0 + w t), C = integral of sin(h0 + w t) over [0, dt]: exact arcs,
        # with the straight-line limit where the yaw rate is (numerically) zero.
        turning = np.abs(w) > _TINY_YAW_RATE_RAD_S
        safe_w = np.where(turning, w, 1.0)
        h1 = h0 + dh
        s_int = np.where(turning, (np.sin(h1) - np.sin(h0)) / safe_w, np.cos(h0) * dt_s)
        c_int = np.where(turning, (np.cos(h0) - np.cos(h1)) / safe_w, np.sin(h0) * dt_s)
        u = self.speed_m_s
        lat = self.lateral_speed_m_s
        wind = np.asarray(wind_m_s, dtype=float)
        dx = u * s_int - lat * c_int + wind[..., 0] * dt_s
        dy = u * c_int + lat * s_int + wind[..., 1] * dt_s
        self.x_m = np.where(live, self.x_m + dx, self.x_m)
        self.y_m = np.where(live, self.y_m + dy, self.y_m)
        self.heading_rad = np.where(live, np.mod(h1, 2.0 * math.pi), h0)

    def ground_velocity_m_s(self, wind_m_s: Sequence[float] | np.ndarray = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """Instantaneous (east, north) ground velocity, m/s: air velocity plus wind."""
        wind = np.asarray(wind_m_s, dtype=float)
        c, s = np.cos(self.heading_rad), np.sin(self.heading_rad)
        ve = self.speed_m_s * c - self.lateral_speed_m_s * s + wind[..., 0]
        vn = self.speed_m_s * s + self.lateral_speed_m_s * c + wind[..., 1]
        live = self.alive & ~self.grounded
        return np.where(live, ve, 0.0), np.where(live, vn, 0.0)


def _relax(current: np.ndarray, target: np.ndarray, dt_s: float, lag_s: float) -> np.ndarray:
    if lag_s <= 0.0:
        return target.copy()
    return target + (current - target) * math.exp(-dt_s / lag_s)


class WindModel:
    """Mean wind plus an Ornstein-Uhlenbeck gust, shared by the whole fleet (one air mass)."""

    def __init__(
        self,
        mean_m_s: Sequence[float] = (0.0, 0.0),
        gust_sigma_m_s: float = 0.0,
        gust_time_constant_s: float = 5.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.mean_m_s = np.asarray(mean_m_s, dtype=float).reshape(2)
        self.gust_sigma_m_s = float(gust_sigma_m_s)
        self.gust_time_constant_s = float(gust_time_constant_s)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._gust_m_s = np.zeros(2)

    def sample(self, dt_s: float) -> np.ndarray:
        """Advance the gust by ``dt_s`` (exact OU discretisation) and return the wind (e, n)."""
        if self.gust_sigma_m_s > 0.0 and dt_s > 0.0:
            decay = math.exp(-dt_s / self.gust_time_constant_s)
            spread = self.gust_sigma_m_s * math.sqrt(1.0 - decay * decay)
            self._gust_m_s = self._gust_m_s * decay + spread * self._rng.standard_normal(2)
        return self.mean_m_s + self._gust_m_s


class GpsModel:
    """Independent Gaussian horizontal error per fix, fixes that are sometimes missing, and outages.

    ``dropout_probability`` loses single fixes independently; an outage (starting at
    ``outage_rate_1_s`` per second, lasting ``outage_s``) loses every fix of that receiver for
    its duration, as a receiver that lost lock does. Outages need the time of each fix.
    """

    def __init__(
        self,
        sigma_m: float = 0.0,
        dropout_probability: float = 0.0,
        rng: np.random.Generator | None = None,
        outage_rate_1_s: float = 0.0,
        outage_s: float = 0.0,
    ) -> None:
        if sigma_m < 0.0 or not (0.0 <= dropout_probability <= 1.0):
            raise ValueError("need sigma_m >= 0 and 0 <= dropout_probability <= 1")
        if outage_rate_1_s < 0.0 or outage_s < 0.0:
            raise ValueError("need outage_rate_1_s >= 0 and outage_s >= 0")
        self.sigma_m = float(sigma_m)
        self.dropout_probability = float(dropout_probability)
        self.outage_rate_1_s = float(outage_rate_1_s)
        self.outage_s = float(outage_s)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._outage_until_s: np.ndarray | None = None
        self._last_s: float | None = None

    def measure(
        self, x_m: np.ndarray, y_m: np.ndarray, now_s: float | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (x_noisy, y_noisy, valid); where ``valid`` is False the fix was lost."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        n = x.shape[0]
        if self.sigma_m > 0.0:
            noise = self._rng.standard_normal((2, n)) * self.sigma_m
            x = x + noise[0]
            y = y + noise[1]
        if self.dropout_probability > 0.0:
            valid = self._rng.random(n) >= self.dropout_probability
        else:
            valid = np.ones(n, dtype=bool)
        if self.outage_rate_1_s > 0.0 and self.outage_s > 0.0 and now_s is not None:
            valid &= ~self._in_outage(n, now_s)
        return x, y, valid

    def _in_outage(self, n: int, now_s: float) -> np.ndarray:
        if self._outage_until_s is None or self._outage_until_s.shape[0] != n:
            self._outage_until_s = np.full(n, -math.inf)
        dt_s = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        if dt_s > 0.0:
            starts = self._rng.random(n) < -math.expm1(-self.outage_rate_1_s * dt_s)
            idle = self._outage_until_s <= now_s
            self._outage_until_s = np.where(starts & idle, now_s + self.outage_s, self._outage_until_s)
        return self._outage_until_s > now_s


class RadarTracks(NamedTuple):
    """One scan of the whole fleet, flat and sorted by observer: offsets are target - own, ENU."""

    observer: np.ndarray
    dx_m: np.ndarray
    dy_m: np.ndarray
    dz_m: np.ndarray
    track_id: np.ndarray


class Radar:
    """A radar on every aircraft: who is within ``range_m`` and inside its beam, relatively.

    The range is slant (3D) when altitudes are given, and the beam covers elevations within
    +-``elevation_fov_rad`` / 2 of the horizon (``math.pi``: everything, the planar radar).
    Neighbours are found with a uniform grid of cell size ``range_m`` (each aircraft looks at
    its own and the 8 adjacent cells), so a scan costs O(n + pairs), not O(n^2). Noise is in
    polar coordinates, as a radar measures it (slant range in metres, bearing and elevation in
    radians); a true contact is reported only if it is in range and beam before noise. Each
    true contact is missed independently with ``miss_probability``; each aircraft also sees
    Poisson(``false_tracks_per_scan``) false tracks, uniform over its disc and beam.
    """

    def __init__(
        self,
        range_m: float,
        range_sigma_m: float = 0.0,
        bearing_sigma_rad: float = 0.0,
        miss_probability: float = 0.0,
        false_tracks_per_scan: float = 0.0,
        rng: np.random.Generator | None = None,
        elevation_fov_rad: float = math.pi,
    ) -> None:
        if not range_m > 0.0:
            raise ValueError(f"range_m must be > 0, got {range_m}")
        if range_sigma_m < 0.0 or bearing_sigma_rad < 0.0 or false_tracks_per_scan < 0.0:
            raise ValueError("noise levels and false_tracks_per_scan must be >= 0")
        if not 0.0 <= miss_probability <= 1.0:
            raise ValueError(f"miss_probability must be in [0, 1], got {miss_probability}")
        if not 0.0 < elevation_fov_rad <= math.pi:
            raise ValueError(f"elevation_fov_rad must be in (0, pi], got {elevation_fov_rad}")
        self.range_m = float(range_m)
        self.range_sigma_m = float(range_sigma_m)
        self.bearing_sigma_rad = float(bearing_sigma_rad)
        self.miss_probability = float(miss_probability)
        self.false_tracks_per_scan = float(false_tracks_per_scan)
        self.elevation_fov_rad = float(elevation_fov_rad)
        self._rng = rng if rng is not None else np.random.default_rng(0)

    def scan(
        self, x_m: np.ndarray, y_m: np.ndarray, alive: np.ndarray | None = None, z_m: np.ndarray | None = None
    ) -> list[np.ndarray]:
        """Contacts of every aircraft: entry i is a (k_i, 2) array of (dx, dy) = other - own.

        A dead aircraft neither sees nor is seen (its entry is empty).
        """
        tracks = self.scan_tracks(x_m, y_m, alive, z_m)
        return _split_by_observer(tracks.observer, np.stack([tracks.dx_m, tracks.dy_m], axis=1), np.asarray(x_m).shape[0])

    def scan_with_ids(
        self, x_m: np.ndarray, y_m: np.ndarray, alive: np.ndarray | None = None, z_m: np.ndarray | None = None
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Like ``scan``, plus per-aircraft track ids (int64 arrays of k_i).

        A true track's id is stable for an (observer, target) pair and says nothing about the
        target's identity to anyone but the simulator; false tracks have ids at or above
        ``FALSE_TRACK_ID_BASE``.
        """
        n = np.asarray(x_m).shape[0]
        tracks = self.scan_tracks(x_m, y_m, alive, z_m)
        offsets = np.stack([tracks.dx_m, tracks.dy_m], axis=1)
        return _split_by_observer(tracks.observer, offsets, n), _split_by_observer(tracks.observer, tracks.track_id, n)

    def scan_tracks(
        self, x_m: np.ndarray, y_m: np.ndarray, alive: np.ndarray | None = None, z_m: np.ndarray | None = None
    ) -> RadarTracks:
        """Every track of every aircraft in flat arrays, by observer (``RadarTracks``).

        The same scan, draw for draw, as ``scan_with_ids``: a caller that encodes all tracks
        at once need not split them per aircraft first. ``z_m`` (altitudes) None = all level.
        """
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        n = x.shape[0]
        z = np.zeros(n) if z_m is None else np.asarray(z_m, dtype=float)
        live = np.ones(n, dtype=bool) if alive is None else np.asarray(alive, dtype=bool)
        obs, tgt = neighbour_pairs(x, y, live, self.range_m)
        dx = x[tgt] - x[obs]
        dy = y[tgt] - y[obs]
        dz = z[tgt] - z[obs]
        if z_m is not None:
            horizontal = np.hypot(dx, dy)
            inside = (horizontal * horizontal + dz * dz <= self.range_m * self.range_m) & (
                np.abs(np.arctan2(dz, horizontal)) <= 0.5 * self.elevation_fov_rad
            )
            obs, tgt, dx, dy, dz = obs[inside], tgt[inside], dx[inside], dy[inside], dz[inside]
        if self.miss_probability > 0.0:
            seen = self._rng.random(obs.shape[0]) >= self.miss_probability
            obs, tgt, dx, dy, dz = obs[seen], tgt[seen], dx[seen], dy[seen], dz[seen]
        if self.range_sigma_m > 0.0 or self.bearing_sigma_rad > 0.0:
            dx, dy, dz = self._noisy(dx, dy, dz, z_m is not None)
        ids = (obs * 7919 + tgt * 104729 + 12345) % FALSE_TRACK_ID_BASE
        if self.false_tracks_per_scan > 0.0:
            f_obs, f_dx, f_dy, f_dz, f_ids = self._false_tracks(n, live)
            obs = np.concatenate([obs, f_obs])
            dx = np.concatenate([dx, f_dx])
            dy = np.concatenate([dy, f_dy])
            dz = np.concatenate([dz, f_dz])
            ids = np.concatenate([ids, f_ids])
        order = np.argsort(obs, kind="stable")
        return RadarTracks(obs[order], dx[order], dy[order], dz[order], ids[order].astype(np.int64))

    def _noisy(self, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray, three_d: bool) -> tuple[np.ndarray, ...]:
        """Polar noise: slant range, bearing and (in 3D) elevation each get their own error."""
        horizontal = np.hypot(dx, dy)
        bearing = np.arctan2(dy, dx)
        if not three_d:
            noise = self._rng.standard_normal((2, dx.shape[0]))
            rng_m = np.abs(horizontal + self.range_sigma_m * noise[0])
            bearing = bearing + self.bearing_sigma_rad * noise[1]
            return rng_m * np.cos(bearing), rng_m * np.sin(bearing), dz
        noise = self._rng.standard_normal((3, dx.shape[0]))
        slant = np.abs(np.hypot(horizontal, dz) + self.range_sigma_m * noise[0])
        bearing = bearing + self.bearing_sigma_rad * noise[1]
        elevation = np.arctan2(dz, horizontal) + self.bearing_sigma_rad * noise[2]
        level = slant * np.cos(elevation)
        return level * np.cos(bearing), level * np.sin(bearing), slant * np.sin(elevation)

    def _false_tracks(self, n: int, live: np.ndarray) -> tuple[np.ndarray, ...]:
        counts = self._rng.poisson(self.false_tracks_per_scan, n) * live
        k = int(counts.sum())
        f_obs = np.repeat(np.arange(n), counts)
        radius = self.range_m * np.sqrt(self._rng.random(k))
        angle = self._rng.random(k) * 2.0 * math.pi
        f_ids = FALSE_TRACK_ID_BASE + self._rng.integers(0, 65535 - FALSE_TRACK_ID_BASE, k)
        half_fov = 0.5 * min(self.elevation_fov_rad, math.pi)
        elevation = (self._rng.random(k) * 2.0 - 1.0) * half_fov if self.elevation_fov_rad < math.pi else np.zeros(k)
        level = radius * np.cos(elevation)
        return f_obs, level * np.cos(angle), level * np.sin(angle), radius * np.sin(elevation), f_ids


def _split_by_observer(observer: np.ndarray, rows: np.ndarray, n: int) -> list[np.ndarray]:
    """``rows`` (sorted by ``observer``) cut into one array per aircraft 0..n-1 (views, no copies)."""
    bounds = np.concatenate([[0], np.cumsum(np.bincount(observer, minlength=n))]).tolist()
    return [rows[a:b] for a, b in zip(bounds[:-1], bounds[1:])]


def neighbour_pairs(
    x_m: np.ndarray, y_m: np.ndarray, alive: np.ndarray, range_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """All ordered pairs (i, j), i != j, both alive, with |p_j - p_i| <= range_m.

    Returned sorted by observer i, then by target j. Small fleets compare every pair (a few
    numpy calls beat the grid's few dozen); larger ones use a uniform grid with cell = range_m.
    Both give the same pairs in the same order.
    """
    live_idx = np.flatnonzero(alive)
    if live_idx.shape[0] < 2:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    x = x_m[live_idx]
    y = y_m[live_idx]
    if x.shape[0] <= DENSE_PAIRS_MAX_AIRCRAFT:
        d2 = (x[None, :] - x[:, None]) ** 2 + (y[None, :] - y[:, None]) ** 2
        close = d2 <= range_m * range_m
        np.fill_diagonal(close, False)
        obs, tgt = np.nonzero(close)
        return live_idx[obs], live_idx[tgt]
    cx = np.floor(x / range_m).astype(np.int64)
    cy = np.floor(y / range_m).astype(np.int64)
    cx -= cx.min() - 1
    cy -= cy.min() - 1
    width = int(cy.max()) + 2
    key = cx * width + cy
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    m = x.shape[0]
    offsets = np.array([ox * width + oy for ox in (-1, 0, 1) for oy in (-1, 0, 1)], dtype=np.int64)
    probe = (key[None, :] + offsets[:, None]).ravel()
    start = np.searchsorted(sorted_key, probe, side="left")
    counts = np.searchsorted(sorted_key, probe, side="right") - start
    total = int(counts.sum())
    if total == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    obs = np.repeat(np.tile(np.arange(m), offsets.shape[0]), counts)
    first = np.cumsum(counts) - counts
    pos = np.arange(total) + np.repeat(start - first, counts)
    tgt = order[pos]
    d2 = (x[tgt] - x[obs]) ** 2 + (y[tgt] - y[obs]) ** 2
    keep = (obs != tgt) & (d2 <= range_m * range_m)
    obs, tgt = obs[keep], tgt[keep]
    sort = np.argsort(obs * m + tgt)
    return live_idx[obs[sort]], live_idx[tgt[sort]]


def points_in_polygon(x: np.ndarray, y: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule point-in-polygon test, vectorised over points."""
    px = polygon[:, 0]
    py = polygon[:, 1]
    qx = np.roll(px, -1)
    qy = np.roll(py, -1)
    inside = np.zeros(x.shape[0], dtype=bool)
    for ax, ay, bx, by in zip(px, py, qx, qy):
        crosses = (ay > y) != (by > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = ax + (y - ay) * (bx - ax) / (by - ay)
        inside ^= crosses & (x < x_cross)
    return inside


def scatter(
    n: int,
    polygon_enu_m: Sequence[Sequence[float]] | np.ndarray,
    rng: np.random.Generator,
    min_separation_m: float = 0.0,
    max_attempts: int = 200_000,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n positions uniform in a polygon, pairwise at least ``min_separation_m`` apart.

    Rejection sampling in the bounding box, accepting candidates in draw order, so the
    result depends only on the generator's state. Headings are uniform in [0, 2 pi).
    Raises ValueError if the polygon cannot hold n aircraft at that separation.
    """
    polygon = np.asarray(polygon_enu_m, dtype=float)
    if polygon.ndim != 2 or polygon.shape[0] < 3 or polygon.shape[1] != 2:
        raise ValueError("polygon_enu_m must be a list of at least 3 [east, north] points")
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    lo = polygon.min(axis=0)
    hi = polygon.max(axis=0)
    xs: list[float] = []
    ys: list[float] = []
    sep2 = min_separation_m * min_separation_m
    drawn = 0
    batch = max(64, 4 * n)
    while len(xs) < n:
        if drawn >= max_attempts:
            raise ValueError(
                f"could not place {n} aircraft {min_separation_m} m apart in the polygon "
                f"after {max_attempts} draws (placed {len(xs)})"
            )
        cand = lo + (hi - lo) * rng.random((batch, 2))
        drawn += batch
        cand = cand[points_in_polygon(cand[:, 0], cand[:, 1], polygon)]
        for cx, cy in cand:
            if sep2 > 0.0 and xs:
                d2 = (np.asarray(xs) - cx) ** 2 + (np.asarray(ys) - cy) ** 2
                if d2.min() < sep2:
                    continue
            xs.append(float(cx))
            ys.append(float(cy))
            if len(xs) == n:
                break
    heading = rng.random(n) * 2.0 * math.pi
    return np.asarray(xs), np.asarray(ys), heading
