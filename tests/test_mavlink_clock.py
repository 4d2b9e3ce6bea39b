"""The backend's clocks: the wall clock pumps while it waits; lock-step falls back to wall time when the
simulator stops answering (so link-loss safety still sees time pass)."""

import socket
import threading

import pytest

from flie_bt.backends.mavlink import channel
from flie_bt.backends.mavlink.clock import LockstepClock, WallClock


def test_wall_clock_waits_and_pumps():
    clock = WallClock(slice_s=0.002)
    calls = []
    t = clock.now() + 0.03
    clock.wait_until(t, lambda: calls.append(1))
    assert clock.now() >= t and len(calls) >= 3
    clock.wait_until(0.0, lambda: calls.append(2))  # in the past: one pump, no wait
    assert calls[-1] == 2


@pytest.fixture
def server():
    srv = socket.create_server(("127.0.0.1", 0))
    answer = threading.Event()
    answer.set()

    def serve():
        conn, _ = srv.accept()
        reader = channel.Reader()
        with conn:
            while True:
                data = conn.recv(4096)
                if not data:
                    return
                for header, _ in reader.feed(data):
                    if answer.is_set():
                        conn.sendall(
                            channel.encode({"op": "time", "id": header["id"], "time": header["until"]})
                        )

    threading.Thread(target=serve, daemon=True).start()
    yield f"tcp:127.0.0.1:{srv.getsockname()[1]}", answer
    srv.close()


def test_lockstep_moves_only_when_the_simulator_answers(server):
    address, answer = server
    client = channel.ChannelClient(address)
    clock = LockstepClock(client, start=2.0, step_timeout=0.2)
    assert clock.now() == 2.0
    clock.wait_until(2.05, lambda: None)
    assert clock.now() == pytest.approx(2.05) and not clock.degraded
    answer.clear()  # the simulator hangs
    clock.wait_until(2.10, lambda: None)
    assert clock.degraded and clock.timeouts == 1 and clock.now() == pytest.approx(2.10)
    import time

    t0 = time.monotonic()
    clock.wait_until(2.20, lambda: None)  # now wall time passes instead
    assert time.monotonic() - t0 >= 0.09 and clock.now() == pytest.approx(2.20)
    client.close()
