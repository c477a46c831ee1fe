"""Bench figures of the hardware path: decoder time against input size (one read), the
command-to-wheel latency over the pty and the NatNet frame rate the real client receives
from `twosr emulate`.

Latency: the host writes a command frame with new wheel speeds at t_send (monotonic clock)
and the emulator stamps the instant it decoded and applied it (status file
``last_valid_frame_s``, the same system-wide monotonic clock). Frame rate and inter-arrival
times from NatNetMarkerSource over a few seconds.

    .venv/bin/python benchmarks/hardware_bench.py [--commands 100] [--framing checked]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from twosr_drake.hardware_interface.link import LULink
from twosr_drake.hardware_interface.natnet_source import NatNetMarkerSource
from twosr_drake.hardware_interface.protocol import (CheckedCommandDecoder, LegacyCommandDecoder,
                                                     LUCommand, encode_checked_command,
                                                     encode_legacy_command)
from twosr_drake.params import Params


def decoder_times() -> None:
    """Wall time of one feed() of n bytes of commands: linear means ms per 100 kB is flat."""
    command = LUCommand((1.25, -2.5, 0.0, 3.0), (1, 0), 1, (0.5, 0.0), 200)
    streams = {"legacy": (LegacyCommandDecoder, encode_legacy_command(command, 15.0)),
               "checked": (CheckedCommandDecoder, encode_checked_command(command, 0, 15.0))}
    for name, (make, message) in streams.items():
        cells = []
        for size in (20_000, 200_000, 2_000_000):
            data = message * (size // len(message))
            start = time.perf_counter()
            decoded = make().feed(data)
            elapsed = time.perf_counter() - start
            cells.append(f"{size // 1000} kB {1e3 * elapsed:.0f} ms ({len(decoded)} msgs)")
        print(f"{name} decoder, one read: " + ", ".join(cells))


def estimate_times(repeats: int = 200) -> None:
    """Configuration estimate per frame: the paper's spline, and refined on the two arcs."""
    from twosr_drake.hardware_interface.mocap import (bridge_marker_points, estimate_configuration,
                                                      even_arc_fractions, world_to_motive)

    params = Params()
    rng = np.random.default_rng(0)
    limit = params.robot.curvature_limit_per_m
    count = params.hardware.natnet_bridge_markers
    frames = [world_to_motive(bridge_marker_points(
        np.r_[rng.uniform(-0.5, 0.5, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-limit, limit, 2)],
        count, params.robot)) for _ in range(repeats)]
    for name, kwargs in (("spline", {}), ("spline + two-arc fit",
                                          {"arc_fractions": even_arc_fractions(count), "robot": params.robot})):
        times = []
        for frame in frames:
            start = time.perf_counter()
            estimate_configuration(frame, params.hardware, **kwargs)
            times.append(time.perf_counter() - start)
        ms = 1e3 * np.array(times)
        print(f"estimate ({name}, {repeats} random frames): median {np.median(ms):.2f} ms, "
              f"p95 {np.percentile(ms, 95):.2f} ms")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--commands", type=int, default=100)
    parser.add_argument("--framing", default="checked", choices=["legacy", "checked"])
    parser.add_argument("--mocap-seconds", type=float, default=5.0)
    args = parser.parse_args()
    decoder_times()
    estimate_times()
    status = Path(tempfile.mkdtemp()) / "status.json"
    emulator = subprocess.Popen([sys.executable, "-m", "twosr_drake.cli", "emulate", "--status-file",
                                 str(status)], stdout=subprocess.PIPE, text=True)
    try:
        pty, natnet = (f.split("=", 1)[1] for f in emulator.stdout.readline().split())
        params = Params()
        params.hardware.serial_port, params.hardware.framing = pty, args.framing
        link = LULink.open(params)
        link.arm(params.hardware.agent_id)
        latencies = []
        for k in range(args.commands):
            sent = time.monotonic()
            link.send(LUCommand((0.01 * (k + 1), 0.0, 0.0, 0.0), (0, 0), 1, (0.0, 0.0)))
            deadline = sent + 1.0
            while time.monotonic() < deadline:
                try:
                    seen = json.loads(status.read_text())
                except (json.JSONDecodeError, FileNotFoundError):
                    continue
                if seen["last_valid_frame_s"] and seen["last_valid_frame_s"] >= sent:
                    latencies.append(seen["last_valid_frame_s"] - sent)
                    break
                time.sleep(0.002)
            time.sleep(0.1 - (time.monotonic() - sent) % 0.1)   # the host's 10 Hz
            link.poll()
        link.send(LULink.stop_command(1))
        lat = 1e3 * np.array(latencies)
        print(f"command-to-wheel latency ({args.framing}, {len(lat)}/{args.commands} commands): "
              f"median {np.median(lat):.2f} ms, p95 {np.percentile(lat, 95):.2f} ms, max {lat.max():.2f} ms")
        arrivals = []
        source = NatNetMarkerSource.from_url(f"natnet://{natnet}", params.hardware)
        source._client.on_data_frame_received_event.handlers.append(lambda f: arrivals.append(time.monotonic()))
        with source:
            time.sleep(args.mocap_seconds)
            rate, dropped, incomplete = source.frame_rate_hz, source.frames_dropped, source.frames_incomplete
        gaps = 1e3 * np.diff(arrivals)
        print(f"NatNet through the emulator: {rate:.1f} Hz (client window), {len(arrivals)} frames in "
              f"{args.mocap_seconds:.0f} s, inter-arrival median {np.median(gaps):.2f} ms, p95 "
              f"{np.percentile(gaps, 95):.2f} ms, max {gaps.max():.2f} ms; dropped {dropped}, "
              f"incomplete {incomplete}")
        link.close()
    finally:
        emulator.terminate()
        emulator.wait(5)
    print(f"load: {os.getloadavg()}")


if __name__ == "__main__":
    main()
