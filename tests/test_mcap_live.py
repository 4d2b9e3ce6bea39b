"""`flie-bt run --live`: the run.mcap channels served on Foxglove's WebSocket protocol while it flies.

A WebSocket client (the `websockets` package) connects as the Foxglove app does (subprotocol
``foxglove.sdk.v1``), reads the server's info and channel advertisements, subscribes, and receives
message data and the server's time: the vehicle's simulated clock, not the wall clock.
"""

from __future__ import annotations

import json
import re
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap_read import read_mcap
from websockets.sync.client import connect

from flie_bt.report.mcap_sink import TOPICS

ROOT = Path(__file__).parent.parent
FLIE = (Path(__file__).parent / "data" / "scripted_flie.yaml").read_text(encoding="utf-8")
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME = 0x01, 0x02  # binary opcodes of the Foxglove WebSocket protocol


def _live_url(proc: subprocess.Popen, timeout: float = 60.0) -> str:
    """The ``live: ws://...`` line `flie-bt run --live` prints on stderr."""
    assert proc.stderr is not None
    deadline = time.monotonic() + timeout
    lines = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line and proc.poll() is not None:
            break
        lines.append(line)
        match = re.match(r"live: (ws://127\.0\.0\.1:\d+)", line)
        if match:
            return match.group(1)
    proc.kill()
    pytest.fail("no live URL printed:\n" + "".join(lines))


@pytest.fixture
def live_run(tmp_path):
    mission = tmp_path / "flie.yaml"
    mission.write_text(FLIE)
    proc = subprocess.Popen(
        [sys.executable, "-m", "flie_bt", "run", str(mission), "--out", str(tmp_path / "run"), "--realtime",
         "--display", "none", "--no-plots", "--live", "0"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        yield proc, _live_url(proc), tmp_path / "run"
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)  # holds, lands and saves, like Ctrl-C
        proc.communicate(timeout=120)


def test_a_client_sees_the_channels_advertised_and_receives_the_mission(live_run):
    proc, url, run_dir = live_run
    with connect(url, subprotocols=[SUBPROTOCOL], max_size=None, open_timeout=30) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels: dict[str, dict] = {}
        info = None
        deadline = time.monotonic() + 30
        while set(TOPICS) - set(channels) and time.monotonic() < deadline:
            frame = ws.recv(timeout=10)
            if not isinstance(frame, str):
                continue  # the server's time (binary) may come before the last advertisement
            message = json.loads(frame)
            if message["op"] == "serverInfo":
                info = message
            elif message["op"] == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
        assert info is not None and info["name"] == "flie-bt" and "time" in info["capabilities"]
        assert set(channels) == set(TOPICS)
        assert channels["/tf"]["schemaName"] == "foxglove.FrameTransform"
        assert channels["/flie/telemetry"]["encoding"] == "json"
        assert json.loads(channels["/flie/telemetry"]["schema"])["title"] == "flie.Telemetry"

        wanted = {1: "/flie/telemetry", 2: "/tf", 3: "/flie/structures"}
        subscriptions = [{"id": sid, "channelId": channels[topic]["id"]} for sid, topic in wanted.items()]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
        rows: list[tuple[int, dict]] = []
        transforms = structures = 0
        clock: list[int] = []
        deadline = time.monotonic() + 30
        while (
            len(rows) < 20 or transforms < 20 or len(clock) < 5 or not structures
        ) and time.monotonic() < deadline:
            frame = ws.recv(timeout=10)
            if isinstance(frame, str):
                continue  # more advertisements, status
            if frame[0] == MESSAGE_DATA:
                sid, log_time = struct.unpack_from("<IQ", frame, 1)
                if wanted[sid] == "/flie/telemetry":
                    rows.append((log_time, json.loads(frame[13:])))
                elif wanted[sid] == "/tf":
                    transforms += 1
                else:
                    structures += 1
            elif frame[0] == TIME:
                clock.append(struct.unpack_from("<Q", frame, 1)[0])
    assert len(rows) >= 20 and transforms >= 20 and len(clock) >= 5
    assert structures >= 1  # sent at the start, before the client connected: repeated live
    times = [row["t"] for _, row in rows]
    assert times == sorted(times) and times[-1] < 60.0  # mission seconds
    assert all(log_time == round(row["t"] * 1e9) for log_time, row in rows)
    assert clock == sorted(clock) and clock[-1] < 60e9  # the server's time is the vehicle's clock
    assert proc.poll() is None  # still flying: this was live
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    recorded = read_mcap(run_dir / "run.mcap")  # the file got the same messages the client did
    by_time = {m.log_time: m.data for m in recorded.on("/flie/telemetry")}
    assert all(by_time[log_time] == json.dumps(row).encode() for log_time, row in rows)


def test_a_taken_port_is_refused_before_the_mission_starts(tmp_path):
    mission = tmp_path / "flie.yaml"
    mission.write_text(FLIE)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run(
            [sys.executable, "-m", "flie_bt", "run", str(mission), "--out", str(tmp_path / "run"),
             "--display", "none", "--live", str(port)],
            cwd=ROOT, capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    assert result.returncode == 2
    assert "error: cannot start the recording" in result.stderr and "Address already in use" in result.stderr
    assert not (tmp_path / "run" / "run.mcap").exists()  # nothing flown, nothing recorded
