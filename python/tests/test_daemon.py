"""Through a real daemon (the `frametree` binary of this repository, one per test on its own
service root): Client, Publisher, PoseStream, blocking and asyncio waits."""

import _thread
import asyncio
import math
import os
import signal
import sys
import threading
import time

import numpy as np
import pytest

import frametree as ft

S = ft.secs

# Seconds after which a call is taken as hanging: far beyond any wait the tests ask for, so it
# says nothing about the machine's speed.
HANG_GUARD = 60.0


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


def test_no_daemon_is_daemon_unavailable_before_the_timeout(root):
    # A timeout no test waits out: the error comes from finding no daemon, not from the clock.
    c = ft.Client(service=root, timeout=HANG_GUARD)
    started = time.monotonic()
    with pytest.raises(ft.DaemonUnavailableError) as e:
        c.lookup("a", "b")
    assert e.value.root == root and time.monotonic() - started < HANG_GUARD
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
    assert 0.5 <= elapsed < HANG_GUARD, elapsed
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
    assert 0.3 <= time.monotonic() - started < HANG_GUARD
    assert isinstance(e.value.last, ft.DaemonUnavailableError)


def test_wait_for_releases_the_gil(client):
    # Another thread runs Python code (the insert the wait waits for) only once the wait has
    # begun: held by the wait, the GIL would keep it from running, and the wait would time out.
    def insert_during_the_wait():
        if call.entered.wait(timeout=HANG_GUARD):
            time.sleep(0.05)
            client.insert_static("map", "gil_free", ft.Se2(1.0, 0.0, 0.0))

    with InNativeCall("wait_for") as call:
        other = InThread(insert_during_the_wait)
        t = client.wait_for("map", "gil_free", timeout=20.0)
    other.join()
    assert t.child == "gil_free" and t.transform.x == pytest.approx(1.0)


def test_wait_for_async_never_blocks_the_loop_and_honours_its_timeout(client):
    async def main():
        # The transform waited for is inserted by another task of the same loop, after the
        # wait began: a wait that blocked the loop would never see it, and would time out.
        async def insert_soon():
            await asyncio.sleep(0.05)
            client.insert_static("map", "by_the_loop", ft.Se2(2.0, 0.0, 0.0))

        inserter = asyncio.get_running_loop().create_task(insert_soon())
        t = await client.wait_for_async("map", "by_the_loop", timeout=20.0)
        await inserter
        assert t.child == "by_the_loop" and t.transform.x == pytest.approx(2.0)

        started = time.monotonic()
        with pytest.raises(ft.NotAvailableError) as e:
            await client.wait_for_async("map", "nowhere", timeout=0.5)
        elapsed = time.monotonic() - started
        assert isinstance(e.value.last, ft.UnknownFrameError)
        assert 0.5 <= elapsed < HANG_GUARD, elapsed

    asyncio.run(main())


def test_wait_for_async_many_at_once_and_cancellation(client):
    async def main():
        started = time.monotonic()
        waits = [client.wait_for_async("map", f"nowhere{i}", timeout=0.5) for i in range(20)]
        results = await asyncio.gather(*waits, return_exceptions=True)
        assert all(isinstance(r, ft.NotAvailableError) for r in results), results
        # Twenty concurrent waits do not queue behind each other: one after the other, they
        # would take at least 20 x 0.5 s on any machine.
        assert time.monotonic() - started < 20 * 0.5
        started = time.monotonic()
        with pytest.raises(asyncio.TimeoutError):
            await asyncio.wait_for(client.wait_for_async("map", "nowhere", timeout=30.0), 0.2)
        # Cancelled, it ended before its own timeout.
        assert time.monotonic() - started < 30.0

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
    assert 0.3 <= time.monotonic() - started < HANG_GUARD


class InNativeCall:
    """Sets ``entered`` once the main thread begins a call of the native method ``name``: a
    profile hook sees the call begin (``c_call``, the last Python event before the native code
    runs). Something started by ``entered`` then happens while the call runs, however slow the
    machine (a fixed sleep would race the call on a loaded one)."""

    def __init__(self, name: str) -> None:
        self.name, self.entered = name, threading.Event()

    def _hook(self, frame, event, arg) -> None:
        if event == "c_call" and getattr(arg, "__name__", None) == self.name:
            sys.setprofile(None)
            self.entered.set()

    def __enter__(self) -> "InNativeCall":
        sys.setprofile(self._hook)
        return self

    def __exit__(self, *exc) -> None:
        sys.setprofile(None)


class CtrlC(InNativeCall):
    """Presses Ctrl-C ``delay`` seconds after the main thread began a native ``wait_for``: by
    ``_thread.interrupt_main`` (Python's own simulation) or by a real SIGINT to the process
    (``os.kill``: the handler Python installed must still be the process's).

    Pressed earlier, before the wait began, a press can be taken by Python code the main thread
    runs first (a finalizer run by the garbage collector swallows the KeyboardInterrupt it
    raises), and then the wait sits out its timeout: that tells nothing about the wait, and is
    why the press waits for the call to begin."""

    def __init__(self, delay: float, real_signal: bool) -> None:
        super().__init__("wait_for")
        self.delay, self.real_signal = delay, real_signal
        self.pressed, self.handler = False, None
        self.presser = threading.Thread(target=self._press, daemon=True)

    def _press(self) -> None:
        if not self.entered.wait(timeout=60) or self.delay < 0:
            return
        time.sleep(self.delay)
        self.handler = signal.getsignal(signal.SIGINT)
        if self.real_signal:
            os.kill(os.getpid(), signal.SIGINT)
        else:
            _thread.interrupt_main()
        self.pressed = True

    def __enter__(self) -> "CtrlC":
        self.presser.start()
        return super().__enter__()

    def __exit__(self, *exc) -> None:
        super().__exit__(*exc)
        if not self.entered.is_set():
            self.delay = -1.0  # no call began: no press
            self.entered.set()
        self.presser.join(timeout=60)
        assert not self.presser.is_alive()


@pytest.fixture
def ctrl_c_raises():
    """Python's own Ctrl-C handler for the test. A process started in the background by a
    non-interactive shell (`cmd &`, `nohup`) inherits SIGINT ignored, Python then installs no
    handler, and neither a real SIGINT nor `interrupt_main()` does anything."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_ctrl_c_interrupts_a_blocking_wait(client, ctrl_c_raises):
    # Presses at many phases of the wait's 50 ms signal checks, simulated and real, on one
    # client; every one ends its 20 s wait with KeyboardInterrupt.
    for i in range(40):
        with CtrlC(delay=(1 + i * 7 % 61) / 1000, real_signal=i % 2 == 1) as press:
            try:
                client.wait_for("map", "nowhere", timeout=20.0)
            except KeyboardInterrupt:
                pass
            except ft.NotAvailableError:
                # What a lost press looked like, for the one who reads the failure.
                kind = "a real SIGINT" if press.real_signal else "interrupt_main()"
                pytest.fail(
                    f"press {i} ({kind}, {press.delay * 1000:.0f} ms after the call began) did not"
                    f" end the wait: pressed={press.pressed}, Python's SIGINT handler then"
                    f" {press.handler!r}"
                )
            else:
                pytest.fail("the wait returned")
        assert press.entered.is_set(), i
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
