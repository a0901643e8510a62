"""Through a real daemon (the `frametree` binary of this repository, one per test on its own
service root): Client, Publisher, PoseStream, blocking and asyncio waits."""

import asyncio
import math
import threading
import time

import numpy as np
import pytest

import frametree as ft

S = ft.secs


def fill(client: ft.Client) -> None:
    client.insert_static("map", "odom", ft.Se2(10.0, 0.0, 0.0))
    client.insert("odom", "base_link", S(1.0), ft.Se2(1.0, 0.0, 0.0))
    client.insert("odom", "base_link", S(2.0), ft.Se2(3.0, 0.0, math.pi / 2))
    client.insert_static("base_link", "laser", ft.Se2(0.5, 0.0, 0.0))


class InThread:
    """Runs fn on another thread after `delay` seconds (Publishers belong to their thread);
    `join()` waits for it and re-raises what it raised."""

    def __init__(self, fn, delay: float = 0.0) -> None:
        self.error: BaseException | None = None

        def run():
            time.sleep(delay)
            try:
                fn()
            except BaseException as exc:  # re-raised by join()
                self.error = exc

        self.thread = threading.Thread(target=run, daemon=True)
        self.thread.start()

    def join(self) -> None:
        self.thread.join(timeout=30)
        assert not self.thread.is_alive()
        if self.error is not None:
            raise self.error


def test_client_answers_as_the_buffer_does(client):
    fill(client)
    b = ft.Buffer()
    b.insert_static("map", "odom", ft.Se2(10.0, 0.0, 0.0))
    b.insert("odom", "base_link", S(1.0), ft.Se2(1.0, 0.0, 0.0))
    b.insert("odom", "base_link", S(2.0), ft.Se2(3.0, 0.0, math.pi / 2))
    b.insert_static("base_link", "laser", ft.Se2(0.5, 0.0, 0.0))
    for at in [None, S(1.0), S(1.25), S(2.0)]:
        remote, local = client.lookup("map", "laser", at), b.lookup("map", "laser", at)
        assert remote.stamp_ns == local.stamp_ns and remote.transform.approx_eq(local.transform, 1e-12)
        assert (remote.parent, remote.child) == ("map", "laser")
    between = client.lookup_between("base_link", S(1.0), "base_link", S(2.0), "odom")
    assert between.transform.approx_eq(b.lookup_between("base_link", S(1.0), "base_link", S(2.0), "odom").transform, 1e-12)
    assert client.can_lookup("map", "laser") and not client.can_lookup("map", "laser", S(5.0))
    assert client.chain("map", "laser") == b.chain("map", "laser")
    assert client.latest_common_time("map", "laser") == S(2.0)
    assert client.frames() == b.frames()
    stamps = np.array([S(1.0), S(1.5), S(2.0)])
    np.testing.assert_allclose(client.lookup_many("map", "laser", stamps), b.lookup_many("map", "laser", stamps), atol=1e-12)


def test_client_errors_are_the_buffer_errors(client):
    fill(client)
    with pytest.raises(ft.ExtrapolationError) as e:
        client.lookup("map", "laser", at=S(3.0))
    assert e.value.kind == "future" and e.value.newest_ns == S(2.0) and e.value.child == "base_link"
    with pytest.raises(ft.UnknownFrameError):
        client.lookup("map", "nowhere")
    with pytest.raises(ft.InvalidFrameError):
        client.lookup("map", "")
    with pytest.raises(TypeError):
        client.lookup("map", "laser", at=2.0)
    with pytest.raises(ft.InsertError) as e:
        client.insert("a", "a", 0, ft.Se2())
    assert e.value.kind == "self_transform"
    with pytest.raises(ft.InsertError) as e:
        client.insert_static("laser", "map", ft.Se2())
    assert e.value.kind == "loop"


def test_no_daemon_is_daemon_unavailable_at_once(root):
    c = ft.Client(service=root, timeout=5.0)
    started = time.monotonic()
    with pytest.raises(ft.DaemonUnavailableError) as e:
        c.lookup("a", "b")
    assert e.value.root == root and time.monotonic() - started < 4.0
    with pytest.raises(ValueError):
        ft.Client(service="bad root with spaces\n")


def test_a_client_is_usable_from_many_threads(client):
    fill(client)
    failures = []

    def read():
        try:
            for _ in range(50):
                assert client.lookup("map", "laser", S(1.5)).stamp_ns == S(1.5)
        except Exception as exc:  # reported below
            failures.append(exc)

    threads = [threading.Thread(target=read) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert failures == []


def test_wait_for_returns_once_the_transform_arrives(client, daemon):
    def publish():
        p = ft.Publisher(service=daemon.root)
        p.send("map", "robot", S(1.0), ft.Se2(1.0, 2.0, 0.0))
        p.flush()

    publisher = InThread(publish, delay=0.3)
    t = client.wait_for("map", "robot", timeout=20.0)
    publisher.join()
    assert t.transform.approx_eq(ft.Se2(1.0, 2.0, 0.0)) and t.stamp_ns == S(1.0)


def test_wait_for_honours_its_timeout(client):
    started = time.monotonic()
    with pytest.raises(ft.NotAvailableError) as e:
        client.wait_for("map", "nowhere", timeout=0.5)
    elapsed = time.monotonic() - started
    assert 0.5 <= elapsed < 3.0, elapsed
    assert isinstance(e.value, TimeoutError) and e.value.after == pytest.approx(0.5)
    assert isinstance(e.value.last, ft.UnknownFrameError) and e.value.target == "map"
    with pytest.raises(ft.InvalidFrameError):
        client.wait_for("map", "", timeout=5.0)
    with pytest.raises(TypeError):
        client.wait_for("map", "x", 1.0, timeout=0.1)


def test_wait_for_without_daemon_honours_its_timeout(root):
    c = ft.Client(service=root)
    started = time.monotonic()
    with pytest.raises(ft.NotAvailableError) as e:
        c.wait_for("a", "b", timeout=0.3)
    assert time.monotonic() - started < 3.0
    assert isinstance(e.value.last, ft.DaemonUnavailableError)


def test_wait_for_releases_the_gil(client):
    ticks = 0
    stop = threading.Event()

    def count():
        nonlocal ticks
        while not stop.is_set():
            ticks += 1

    counter = threading.Thread(target=count)
    counter.start()
    try:
        before = ticks
        with pytest.raises(ft.NotAvailableError):
            client.wait_for("map", "nowhere", timeout=1.0)
        during = ticks - before
    finally:
        stop.set()
        counter.join()
    # Holding the GIL for the wait would leave the counter at a handful of ticks (one switch
    # interval at most); released, it runs the whole second.
    assert during > 10_000, during


def test_wait_for_async_never_blocks_the_loop_and_honours_its_timeout(client, daemon):
    async def main():
        ticks = 0

        async def tick():
            nonlocal ticks
            while True:
                await asyncio.sleep(0.01)
                ticks += 1

        ticker = asyncio.create_task(tick())
        started = time.monotonic()
        with pytest.raises(ft.NotAvailableError) as e:
            await client.wait_for_async("map", "nowhere", timeout=0.5)
        elapsed = time.monotonic() - started
        ticker.cancel()
        assert isinstance(e.value.last, ft.UnknownFrameError)
        assert 0.5 <= elapsed < 3.0, elapsed
        assert ticks >= 10, ticks  # ~50 expected; a blocked loop gets none

        # And it resolves as soon as the transform comes.
        def publish():
            p = ft.Publisher(service=daemon.root)
            p.send("map", "robot", S(1.0), ft.Se2(1.0, 0.0, 0.0))
            p.flush()

        publisher = InThread(publish, delay=0.2)
        t = await client.wait_for_async("map", "robot", timeout=20.0)
        await asyncio.get_running_loop().run_in_executor(None, publisher.join)
        assert t.child == "robot" and t.transform.x == pytest.approx(1.0)

    asyncio.run(main())


def test_wait_for_async_many_at_once_and_cancellation(client):
    async def main():
        started = time.monotonic()
        waits = [client.wait_for_async("map", f"nowhere{i}", timeout=0.5) for i in range(20)]
        results = await asyncio.gather(*waits, return_exceptions=True)
        assert all(isinstance(r, ft.NotAvailableError) for r in results), results
        # Twenty concurrent waits do not queue behind each other.
        assert time.monotonic() - started < 3.0
        started = time.monotonic()
        with pytest.raises(asyncio.TimeoutError):
            await asyncio.wait_for(client.wait_for_async("map", "nowhere", timeout=30.0), 0.2)
        assert time.monotonic() - started < 3.0

    asyncio.run(main())


def test_publisher_sends_batches_statics_and_refuses_bad_input(client, daemon):
    p = ft.Publisher(service=daemon.root)
    p.send_static("map", "odom", ft.Se2(1.0, 0.0, 0.0))
    p.send("odom", "base", S(1.0), ft.Se2(0.0, 1.0, 0.0))
    p.send_batch([ft.StampedTransform("odom", "base", S(2.0), ft.Se2(0.0, 2.0, 0.0)),
                  ft.StampedTransform("odom", "arm", S(2.0), ft.Se2(0.0, 0.0, 1.0))])
    with pytest.raises(ft.InsertError) as e:
        p.send_batch([ft.StampedTransform("odom", "base", S(3.0), ft.Se2()),
                      ft.StampedTransform("x", "x", S(3.0), ft.Se2())])
    assert e.value.index == 1 and e.value.kind == "self_transform"
    with pytest.raises(TypeError):
        p.send("odom", "base", 3.0, ft.Se2())
    p.flush()
    assert p.batches_sent >= 3 and p.id != 0
    assert client.lookup("map", "base").transform.approx_eq(ft.Se2(1.0, 2.0, 0.0))
    assert client.lookup("map", "base").stamp_ns == S(2.0)  # the refused batch sent nothing
    assert client.frames() == ["arm", "base", "map", "odom"]


def test_client_clear_as_tf2(client, daemon):
    client.insert_static("map", "odom", ft.Se2(1.0, 0.0, 0.0))
    client.insert("odom", "base", S(1.0), ft.Se2(0.5, 0.0, 0.0))
    assert client.latest_common_time("map", "base") == S(1.0)
    assert client.clear(dynamic_only=True) >= 1
    assert client.lookup("map", "odom").transform.approx_eq(ft.Se2(1.0, 0.0, 0.0)), "statics stay"
    with pytest.raises(ft.LookupError):
        client.lookup("map", "base")
    client.clear()
    with pytest.raises(ft.LookupError):
        client.lookup("map", "odom")


def test_publisher_without_daemon(root):
    p = ft.Publisher(service=root, timeout=0.2)
    with pytest.raises(ft.DaemonUnavailableError):
        p.send("a", "b", 0, ft.Se2())


def test_pose_stream_latest_wait_next_and_iteration(client, daemon):
    p = ft.Publisher(service=daemon.root)
    p.send_static("map", "odom", ft.Se2(1.0, 0.0, 0.0))
    p.send("odom", "base", S(1.0), ft.Se2(0.0, 0.0, 0.0))
    p.flush()
    stream = client.stream("map", "base")
    assert (stream.target, stream.source) == ("map", "base")
    first = stream.wait_next(timeout=10.0)
    assert first.transform.approx_eq(ft.Se2(1.0, 0.0, 0.0)) and first.parent == "map"
    p.send("odom", "base", S(2.0), ft.Se2(0.0, 5.0, 0.0))
    p.flush()
    second = next(iter(stream))
    assert second.stamp_ns == S(2.0) and second.transform.approx_eq(ft.Se2(1.0, 5.0, 0.0))
    latest = stream.latest()
    assert latest is not None and latest.stamp_ns == S(2.0)
    assert stream.received >= 2
    started = time.monotonic()
    with pytest.raises(ft.DaemonTimeoutError):
        stream.wait_next(timeout=0.3)
    assert 0.3 <= time.monotonic() - started < 3.0


def test_ctrl_c_interrupts_a_blocking_wait(client):
    import _thread

    interrupter = threading.Timer(0.3, _thread.interrupt_main)
    interrupter.start()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        client.wait_for("map", "nowhere", timeout=30.0)
    interrupter.join()
    assert time.monotonic() - started < 10.0
    # The client still works afterwards.
    client.insert_static("map", "here", ft.Se2())
    assert client.wait_for("map", "here", timeout=10.0).child == "here"


def test_publishers_and_streams_refuse_other_threads_clearly(client, daemon):
    p = ft.Publisher(service=daemon.root)
    p.send_static("map", "odom", ft.Se2())
    p.flush()
    stream = client.stream("map", "odom")
    errors = []

    def use():
        for call in (lambda: p.send("map", "odom", 0, ft.Se2()), lambda: stream.latest(), lambda: p.id):
            try:
                call()
            except RuntimeError as exc:
                errors.append(str(exc))

    t = threading.Thread(target=use)
    t.start()
    t.join()
    assert len(errors) == 3 and all("belongs to the thread that made it" in e for e in errors), errors
    # Still fine on their own thread.
    p.send("map", "odom", 5, ft.Se2(1.0, 0.0, 0.0))
    p.flush()
    assert stream.wait_next(timeout=10.0).stamp_ns >= 0
