"""The loopback simulator's side channel: simulated camera frames and (optionally) the lock-step clock.

A real vehicle has no such channel: its camera is a RealSense on the companion and time is the wall
clock. The loopback flight controller serves both over one TCP connection so that the mission runs the
same code path behind them. It lives with its client, the MAVLink backend; the simulator
(:mod:`flie_bt.vehicle_sim`) imports it to serve it. The protocol is deliberately small:

* every message is ``[4-byte big-endian n][n bytes of UTF-8 JSON header][blob 0][blob 1]...``, the
  header's ``"blobs"`` listing the byte length of each binary blob (absent: none);
* requests (client → simulator) carry ``"op"`` and an integer ``"id"``; every reply echoes ``"id"``:

  ``{"op": "hello"}`` → ``{"op": "hello", "lockstep": bool, "time": s}``

  ``{"op": "step", "until": s}`` → ``{"op": "time", "time": s}`` once the simulation reached ``until``
  (lock-step only: the simulator's clock does not move otherwise; in free-run the reply is immediate)

  ``{"op": "frame"}`` → ``{"op": "frame", "time": s, "intrinsics": [w, h, fx, fy, cx, cy],
  "T_world_optical": [16 numbers, row-major], "blobs": [depth, rgb]}`` with depth float32 metres
  (0 = invalid) and rgb uint8 H x W x 3, both C order; rendered at the simulator's current time.

  errors: ``{"op": "error", "message": "..."}``.
"""

from __future__ import annotations

import contextlib
import json
import select
import socket
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from flie_bt.perception.camera import CameraIntrinsics

_LEN = struct.Struct(">I")
MAX_HEADER = 1 << 20


def encode(header: dict[str, Any], blobs: tuple[bytes, ...] = ()) -> bytes:
    """One message: length, JSON header (with the blob sizes), blobs."""
    head = dict(header)
    if blobs:
        head["blobs"] = [len(b) for b in blobs]
    text = json.dumps(head).encode()
    return _LEN.pack(len(text)) + text + b"".join(blobs)


class Reader:
    """Reassembles messages from a byte stream (partial reads welcome)."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> Iterator[tuple[dict[str, Any], list[bytes]]]:
        """Add ``data``; yield every complete (header, blobs)."""
        self._buf += data
        while True:
            if len(self._buf) < 4:
                return
            (n,) = _LEN.unpack_from(self._buf)
            if n > MAX_HEADER:
                raise ValueError(f"channel header of {n} bytes: not a flie-bt channel?")
            if len(self._buf) < 4 + n:
                return
            header = json.loads(bytes(self._buf[4 : 4 + n]))
            sizes = header.get("blobs", [])
            total = 4 + n + sum(sizes)
            if len(self._buf) < total:
                return
            blobs, at = [], 4 + n
            for size in sizes:
                blobs.append(bytes(self._buf[at : at + size]))
                at += size
            del self._buf[:total]
            yield header, blobs


def parse_address(address: str) -> tuple[str, int]:
    """``tcp:HOST:PORT`` or ``HOST:PORT`` → (host, port)."""
    text = address[4:] if address.startswith("tcp:") else address
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"expected tcp:HOST:PORT, got {address!r}")
    return host, int(port)


@dataclass(frozen=True)
class Frame:
    """A frame as it crossed the channel."""

    time: float
    depth: np.ndarray
    rgb: np.ndarray | None
    intrinsics: CameraIntrinsics
    T_world_optical: np.ndarray


def frame_message(request_id: int, frame: Frame) -> bytes:
    """The reply to a frame request."""
    k = frame.intrinsics
    header = {
        "op": "frame",
        "id": request_id,
        "time": frame.time,
        "intrinsics": [k.width, k.height, k.fx, k.fy, k.cx, k.cy],
        "T_world_optical": np.asarray(frame.T_world_optical, dtype=float).reshape(16).tolist(),
        "rgb": frame.rgb is not None,
    }
    blobs = [np.ascontiguousarray(frame.depth, dtype=np.float32).tobytes()]
    if frame.rgb is not None:
        blobs.append(np.ascontiguousarray(frame.rgb, dtype=np.uint8).tobytes())
    return encode(header, tuple(blobs))


def decode_frame(header: dict[str, Any], blobs: list[bytes]) -> Frame:
    """A :class:`Frame` from a frame reply."""
    w, h, fx, fy, cx, cy = header["intrinsics"]
    w, h = int(w), int(h)
    depth = np.frombuffer(blobs[0], dtype=np.float32).reshape(h, w).copy()
    rgb = np.frombuffer(blobs[1], dtype=np.uint8).reshape(h, w, 3).copy() if header.get("rgb") else None
    return Frame(
        float(header["time"]),
        depth,
        rgb,
        CameraIntrinsics(w, h, float(fx), float(fy), float(cx), float(cy)),
        np.asarray(header["T_world_optical"], dtype=float).reshape(4, 4),
    )


class ChannelClient:
    """The backend's end of the channel (one thread; requests and replies matched by id)."""

    def __init__(self, address: str, connect_timeout: float = 5.0) -> None:
        host, port = parse_address(address)
        self.sock = socket.create_connection((host, port), timeout=connect_timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock.setblocking(False)
        self._reader = Reader()
        self._next_id = 1
        self._replies: dict[int, tuple[dict[str, Any], list[bytes]]] = {}
        self.closed = False

    def request(self, op: str, **fields: Any) -> int:
        """Send a request; its id."""
        rid = self._next_id
        self._next_id += 1
        self.sock.sendall(encode({"op": op, "id": rid, **fields}))
        return rid

    def poll(self, timeout: float = 0.0) -> None:
        """Read what has arrived (waiting up to ``timeout`` s for the first bytes)."""
        if self.closed:
            return
        ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        while ready:
            try:
                data = self.sock.recv(1 << 20)
            except BlockingIOError:
                return
            if not data:
                self.closed = True
                return
            for header, blobs in self._reader.feed(data):
                self._replies[int(header.get("id", 0))] = (header, blobs)
            ready, _, _ = select.select([self.sock], [], [], 0.0)

    def take(self, rid: int) -> tuple[dict[str, Any], list[bytes]] | None:
        """The reply to request ``rid`` if it has arrived (removed from the buffer)."""
        return self._replies.pop(rid, None)

    def wait(self, rid: int, timeout: float) -> tuple[dict[str, Any], list[bytes]] | None:
        """The reply to ``rid``, waiting up to ``timeout`` wall seconds; None on timeout."""
        deadline = time.monotonic() + timeout
        while True:
            got = self.take(rid)
            if got is not None or self.closed:
                return got
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.poll(min(left, 0.05))

    def call(self, op: str, timeout: float, **fields: Any) -> tuple[dict[str, Any], list[bytes]] | None:
        """Request and wait for the reply."""
        return self.wait(self.request(op, **fields), timeout)

    def close(self) -> None:
        """Close the socket; safe to call twice."""
        self.closed = True
        with contextlib.suppress(OSError):
            self.sock.close()
