"""Bench figures of the hardware path: decoder time against input size (one read), the
command-to-wheel latency over the pty and the NatNet frame rate the real client receives
from `twosr emulate`.

Latency: the host writes a command frame with new wheel speeds at t_send (monotonic clock)
and the emulator stamps the instant it decoded and applied it (status file
``last_valid_frame_s``, the same system-wide monotonic clock), in both framings. Frame rate
and inter-arrival times from NatNetMarkerSource over a few seconds, unicast and multicast.
One command, bounded (--timeout-s, default 300 s; about a minute on a quiet machine):

    .venv/bin/python benchmarks/hardware_bench.py [--commands 100] [--framing checked legacy]
"""

import argparse
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from twosr_drake.hardware_interface.link import LULink
from twosr_drake.hardware_interface.natnet_source import NatNetMarkerSource
from twosr_drake.hardware_interface.protocol import (
    CheckedCommandDecoder,
    LegacyCommandDecoder,
    LUCommand,
    encode_checked_command,
    encode_legacy_command,
)
from twosr_drake.params import Params


def decoder_times() -> None:
    """Wall time of one feed() of n bytes of commands: linear means ms per 100 kB is flat."""
    command = LUCommand((1.25, -2.5, 0.0, 3.0), (1, 0), 1, (0.5, 0.0), 200)
    streams = {
        "legacy": (LegacyCommandDecoder, encode_legacy_command(command, 15.0)),
        "checked": (CheckedCommandDecoder, encode_checked_command(command, 0, 15.0)),
    }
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
    from twosr_drake.hardware_interface.mocap import (
        bridge_marker_points,
        estimate_configuration,
        even_arc_fractions,
        world_to_motive,
    )

    params = Params()
    rng = np.random.default_rng(0)
    limit = params.robot.curvature_limit_per_m
    count = params.hardware.natnet_bridge_markers
    frames = [
        world_to_motive(
            bridge_marker_points(
                np.r_[
                    rng.uniform(-0.5, 0.5, 2),
                    rng.uniform(-np.pi, np.pi),
                    rng.uniform(-limit, limit, 2),
                ],
                count,
                params.robot,
            )
        )
        for _ in range(repeats)
    ]
    for name, kwargs in (
        ("spline", {}),
        (
            "spline + two-arc fit",
            {"arc_fractions": even_arc_fractions(count), "robot": params.robot},
        ),
    ):
        times = []
        for frame in frames:
            start = time.perf_counter()
            estimate_configuration(frame, params.hardware, **kwargs)
            times.append(time.perf_counter() - start)
        ms = 1e3 * np.array(times)
        print(
            f"estimate ({name}, {repeats} random frames): median {np.median(ms):.2f} ms, "
            f"p95 {np.percentile(ms, 95):.2f} ms"
        )


class _Emulator:
    """`twosr emulate` in a subprocess, its start line read within a deadline."""

    def __init__(self, *args, start_timeout_s: float = 30.0):
        self.status = Path(tempfile.mkdtemp()) / "status.json"
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "twosr_drake.cli",
                "emulate",
                "--status-file",
                str(self.status),
                *args,
            ],
            stdout=subprocess.PIPE,
            text=True,
        )
        ready, _, _ = select.select([self.process.stdout], [], [], start_timeout_s)
        if not ready:
            self.close()
            raise TimeoutError(f"twosr emulate printed nothing within {start_timeout_s} s")
        self.fields = dict(f.split("=", 1) for f in self.process.stdout.readline().split())

    def close(self):
        self.process.terminate()
        try:
            self.process.wait(5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


def command_latency(framing: str, commands: int) -> None:
    """Host write (monotonic stamp) to the emulator's stamp of the applied command, at 10 Hz."""
    emulator = _Emulator()
    try:
        params = Params()
        params.hardware.serial_port, params.hardware.framing = emulator.fields["pty"], framing
        link = LULink.open(params)
        link.arm(params.hardware.agent_id)
        latencies = []
        for k in range(commands):
            sent = time.monotonic()
            link.send(LUCommand((0.01 * (k + 1), 0.0, 0.0, 0.0), (0, 0), 1, (0.0, 0.0)))
            deadline = sent + 1.0
            while time.monotonic() < deadline:
                try:
                    seen = json.loads(emulator.status.read_text())
                except (json.JSONDecodeError, FileNotFoundError):
                    continue
                if seen["last_valid_frame_s"] and seen["last_valid_frame_s"] >= sent:
                    latencies.append(seen["last_valid_frame_s"] - sent)
                    break
                time.sleep(0.002)
            time.sleep(max(0.0, 0.1 - (time.monotonic() - sent)))  # the host's 10 Hz
            link.poll()
        link.send(LULink.stop_command(1))
        link.close()
    finally:
        emulator.close()
    lat = 1e3 * np.array(latencies)
    print(
        f"command-to-wheel latency ({framing}, {len(lat)}/{commands} commands applied within 1 s): "
        f"median {np.median(lat):.2f} ms, p95 {np.percentile(lat, 95):.2f} ms, max {lat.max():.2f} ms"
    )


def natnet_rate(seconds: float, multicast: bool) -> None:
    """Frames the real client receives from the emulator: rate and inter-arrival times."""
    group, port = "239.255.142.7", 0
    if multicast:
        import socket

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
    emulator = _Emulator(*(["--natnet-multicast", f"{group}:{port}"] if multicast else []))
    try:
        url = f"natnet://{emulator.fields['natnet']}" + (
            f"?multicast={group}&data_port={port}" if multicast else ""
        )
        arrivals = []
        source = NatNetMarkerSource.from_url(url, Params().hardware)
        source._client.on_data_frame_received_event.handlers.append(
            lambda f: arrivals.append(time.monotonic())
        )
        with source:
            time.sleep(seconds)
            rate, dropped, incomplete = (
                source.frame_rate_hz,
                source.frames_dropped,
                source.frames_incomplete,
            )
    finally:
        emulator.close()
    gaps = 1e3 * np.diff(arrivals)
    print(
        f"NatNet {'multicast' if multicast else 'unicast'} through the emulator: {rate:.1f} Hz "
        f"(client window), {len(arrivals)} frames in {seconds:.0f} s, inter-arrival median "
        f"{np.median(gaps):.2f} ms, p95 {np.percentile(gaps, 95):.2f} ms, max {gaps.max():.2f} ms; "
        f"dropped {dropped}, incomplete {incomplete}"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--commands", type=int, default=100, help="commands per framing")
    parser.add_argument(
        "--framing", nargs="+", default=["checked", "legacy"], choices=["legacy", "checked"]
    )
    parser.add_argument("--mocap-seconds", type=float, default=5.0)
    parser.add_argument(
        "--timeout-s", type=float, default=300.0, help="give up (exit 1) after this long in all"
    )
    args = parser.parse_args()
    signal.signal(
        signal.SIGALRM, lambda *_: sys.exit(f"hardware_bench: over {args.timeout_s} s, stopped")
    )
    signal.setitimer(signal.ITIMER_REAL, args.timeout_s)
    print(f"load before: {os.getloadavg()}")
    decoder_times()
    estimate_times()
    for framing in args.framing:
        command_latency(framing, args.commands)
    for multicast in (False, True):
        natnet_rate(args.mocap_seconds, multicast)
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
