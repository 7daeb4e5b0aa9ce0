"""How fast the simulator runs: prints numbers, asserts nothing.

    python benchmarks/bench_sitl.py [--vehicles 32] [--seconds 4] [--runs 3] [--tick-hz 20 50]

1. The pure world step (dynamics + radar scan) for 1024 aircraft.
2. The UDP simulator with N aircraft, 10 Hz telemetry and 10 Hz radar, at the highest
   speed-up it sustains (``--speedup max``), for each tick rate: simulated seconds per wall
   second, median of ``--runs`` runs, with one draining reader for every aircraft's autopilot
   and radar sockets in another process. Also per CPU second of the simulator's process,
   which is what one core sustains when the machine is shared (the wall figure then also
   counts time the OS gave to other processes).
"""

from __future__ import annotations

import argparse
import asyncio
import math
import multiprocessing
import os
import socket
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from sitl.config import load_mission  # noqa: E402
from sitl.server import SitlOptions, SitlServer  # noqa: E402
from sitl.world import AirframeParams, FleetDynamics, Radar, scatter  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _drain(ports: list[int], seconds: float, counts) -> None:
    """Receive and discard everything sent to ``ports`` (a client that keeps up)."""
    import selectors

    sel = selectors.DefaultSelector()
    socks = []
    for port in ports:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        s.bind(("127.0.0.1", port))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ)
        socks.append(s)
    received = 0
    nbytes = 0
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for key, _ in sel.select(0.1):
            while True:
                try:
                    data = key.fileobj.recv(65535)
                except BlockingIOError:
                    break
                received += 1
                nbytes += len(data)
    counts[0] = received
    counts[1] = nbytes


def bench_udp(vehicles: int, seconds: float, autopilot: str, tick_hz: float) -> dict[str, float]:
    mission = load_mission(os.path.join(ROOT, "mission_configs", "monterey_bay.yaml"))
    options = SitlOptions(
        vehicles=vehicles, autopilot=autopilot, speedup=math.inf, base_port=31540, radar_base_port=31740, tick_hz=tick_hz,
        gcs_port=31400, seed=1,
    )
    server = SitlServer(mission, options)
    if autopilot == "ardupilot":
        # ArduPilot streams nothing unasked; ask for position/attitude at the mission's rate.
        from pymavlink.dialects.v20 import all as mavlink

        for v in server.vehicles:
            for stream in (mavlink.MAV_DATA_STREAM_POSITION, mavlink.MAV_DATA_STREAM_EXTRA1):
                msg = mavlink.MAVLink_request_data_stream_message(v.system_id, 1, stream, int(mission.telemetry_rate_hz), 1)
                v.handle(msg, 0, 0.0)
    ports = [options.base_port + i for i in range(vehicles)] + [options.radar_base_port + i for i in range(vehicles)]
    counts = multiprocessing.Array("d", 2)
    reader = multiprocessing.Process(target=_drain, args=(ports, seconds + 2.0, counts))
    reader.start()
    time.sleep(0.5)

    async def run() -> tuple[float, float]:
        await server.open()
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        loop.call_later(seconds, stop.set)
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        await server.serve(stop)
        wall = time.perf_counter() - wall0
        cpu = time.process_time() - cpu0
        server.close()
        return wall, cpu

    wall_s, cpu_s = asyncio.run(run())
    reader.join()
    out = server.stats
    return {
        "sim_s": server.now_s,
        "wall_s": wall_s,
        "cpu_s": cpu_s,
        "datagrams": out["datagrams_out"],
        "megabytes": out["bytes_out"] / 1e6,
        "received": int(counts[0]),
        "telemetry_hz": mission.telemetry_rate_hz,
        "radar_hz": mission.radar_rate_hz,
    }


def report_udp(vehicles: int, seconds: float, autopilot: str, tick_hz: float, runs: int) -> None:
    results = [bench_udp(vehicles, seconds, autopilot, tick_hz) for _ in range(runs)]
    wall = [r["sim_s"] / r["wall_s"] for r in results]
    cpu = [r["sim_s"] / r["cpu_s"] for r in results]
    last = results[-1]
    print(
        f"udp sitl: {vehicles} x {autopilot} plane, tick {tick_hz:g} Hz, telemetry {last['telemetry_hz']:g} Hz, "
        f"radar {last['radar_hz']:g} Hz, {runs} runs of {seconds:g} wall s"
    )
    print(
        f"  speed-up median {statistics.median(wall):.1f}x sim s per wall s "
        f"(runs: {', '.join(f'{x:.1f}' for x in wall)}); per CPU second of the simulator "
        f"{statistics.median(cpu):.1f}x (runs: {', '.join(f'{x:.1f}' for x in cpu)})"
    )
    print(
        f"  last run: {last['datagrams']} datagrams ({last['megabytes']:.1f} MB) in {last['sim_s']:.1f} sim s, "
        f"{last['datagrams'] / last['sim_s']:.0f} per sim s; reader got {last['received']}"
    )


def bench_world(n: int = 1024, steps: int = 200, runs: int = 3) -> None:
    """CPU time per call (median of ``runs``), so other processes on the machine do not count."""
    rng = np.random.default_rng(0)
    poly = [[-2500, -2000], [2500, -2000], [2500, 2000], [-2500, 2000]]
    x, y, heading = scatter(n, poly, rng)
    fleet = FleetDynamics(x, y, heading, 18.0, AirframeParams(14.0, 28.0, 0.3, 0.5, 0.3))
    radar = Radar(150.0, 3.0, 0.01, 0.05, 0.1, rng=rng)
    speed = rng.uniform(14, 28, n)
    yaw = rng.uniform(-0.3, 0.3, n)
    step_us, scan_ms = [], []
    contacts = 0
    for _ in range(runs):
        t0 = time.process_time()
        for _ in range(steps):
            fleet.command(speed, yaw)
            fleet.step(0.05)
        step_us.append((time.process_time() - t0) / steps * 1e6)
        t0 = time.process_time()
        contacts = 0
        for _ in range(steps // 4):
            contacts += sum(c.shape[0] for c in radar.scan(fleet.x_m, fleet.y_m, fleet.alive))
        scan_ms.append((time.process_time() - t0) / (steps // 4) * 1e3)
    print(f"world: {n} aircraft, step {statistics.median(step_us):.0f} us, radar scan "
          f"{statistics.median(scan_ms):.2f} ms ({contacts / (steps // 4):.0f} contacts/scan), CPU time, median of {runs}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--vehicles", type=int, default=32)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    parser.add_argument("--tick-hz", type=float, nargs="+", default=[20.0, 50.0])
    args = parser.parse_args()
    bench_world()
    for tick_hz in args.tick_hz:
        report_udp(args.vehicles, args.seconds, args.autopilot, tick_hz, args.runs)


if __name__ == "__main__":
    main()
