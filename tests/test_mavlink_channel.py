"""The side channel's framing: messages survive any split of the byte stream; frames round-trip."""

import numpy as np
import pytest

from flie_bt.backends.mavlink import channel
from flie_bt.perception.camera import CameraIntrinsics


def test_messages_reassemble_from_any_split():
    data = (
        channel.encode({"op": "a", "id": 1})
        + channel.encode({"op": "b", "id": 2}, (b"xyz", b""))
        + channel.encode({"op": "c", "id": 3})
    )
    for cut in range(1, len(data)):
        reader = channel.Reader()
        got = list(reader.feed(data[:cut])) + list(reader.feed(data[cut:]))
        assert [h["op"] for h, _ in got] == ["a", "b", "c"]
        assert got[1][1] == [b"xyz", b""]


def test_frame_round_trip():
    k = CameraIntrinsics(8, 4, 5.0, 6.0, 3.5, 1.5)
    depth = np.arange(32, dtype=np.float32).reshape(4, 8)
    rgb = np.arange(96, dtype=np.uint8).reshape(4, 8, 3)
    pose = np.eye(4)
    pose[:3, 3] = [1.0, 2.0, 3.0]
    data = channel.frame_message(7, channel.Frame(1.25, depth, rgb, k, pose))
    ((header, blobs),) = channel.Reader().feed(data)
    assert header["id"] == 7
    frame = channel.decode_frame(header, blobs)
    assert frame.time == 1.25 and frame.intrinsics == k
    assert np.array_equal(frame.depth, depth) and np.array_equal(frame.rgb, rgb)
    assert np.array_equal(frame.T_world_optical, pose)
    no_rgb = channel.decode_frame(
        *next(channel.Reader().feed(channel.frame_message(8, channel.Frame(0, depth, None, k, pose))))
    )
    assert no_rgb.rgb is None


def test_addresses_and_garbage():
    assert channel.parse_address("tcp:127.0.0.1:14600") == ("127.0.0.1", 14600)
    assert channel.parse_address("localhost:1") == ("localhost", 1)
    with pytest.raises(ValueError):
        channel.parse_address("udpin:127.0.0.1")
    with pytest.raises(ValueError, match="not a flie-bt channel"):
        list(channel.Reader().feed(b"\xff\xff\xff\xff"))
