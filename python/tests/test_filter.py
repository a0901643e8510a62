"""MessageFilter from Python: each failure reason, the order, the blocking wait and asyncio,
over a Buffer and through a daemon."""

import asyncio
import threading

import pytest

import frametree as ft

S = ft.secs


def odom(target, *times: float) -> None:
    for t in times:
        target.insert("odom", "base_link", S(t), ft.Se2(t, 0.0, 0.0))


def test_ready_messages_come_back_in_the_order_added():
    b = ft.Buffer()
    odom(b, 0.0, 1.0)
    f = ft.MessageFilter(b, "odom", 10)
    f.add("base_link", S(3.0), "first, waits")
    f.add("base_link", S(0.5), "second, ready at add")
    assert f.waiting == 1
    odom(b, 4.0)
    got = f.poll()
    assert [m for m, _ in got] == ["first, waits", "second, ready at add"]
    assert isinstance(got[1][1], ft.StampedTransform)
    assert got[1][1].transform.x == pytest.approx(0.5)
    assert got[1][1].parent == "odom"
    assert f.counters()["passed"] == 2


def test_every_failure_reason():
    b = ft.Buffer(cache_duration_ns=S(1.0))
    odom(b, 10.0, 11.0)
    f = ft.MessageFilter(b, "odom", queue_size=1, timeout_s=0.05)
    f.add("", S(10.5), "no frame")
    f.add("base_link", S(5.0), "too old")
    f.add("base_link", S(12.0), "dropped for the next")
    f.add("laser", S(10.5), "laser never comes")
    assert f.wait(timeout=30.0) == []  # returns once the laser message's 50 ms are up
    reasons = dict((m, r) for m, r in f.failures())
    assert reasons == {
        "no frame": "empty_frame_id",
        "too old": "out_the_back",
        "dropped for the next": "queue_full",
        "laser never comes": "no_transform",
    }
    assert f.failures() == []
    c = f.counters()
    assert (c["added"], c["queue_full"], c["out_the_back"], c["no_transform"], c["empty_frame_id"]) == (4, 1, 1, 1, 1)


def test_wait_returns_when_another_thread_inserts():
    b = ft.Buffer()
    odom(b, 0.0)
    f = ft.MessageFilter(b, "odom")
    f.add("base_link", S(0.5), {"scan": 1})
    t = threading.Thread(target=odom, args=(b, 1.0))
    t.start()
    got = []
    while not got:
        got = f.wait(timeout=30.0)
    t.join()
    assert got[0][0] == {"scan": 1}


def test_a_bad_source_or_target_is_refused():
    with pytest.raises(TypeError):
        ft.MessageFilter("not a buffer", "odom")
    with pytest.raises(ValueError):
        ft.MessageFilter(ft.Buffer(), "/odom")
    with pytest.raises(TypeError):
        ft.MessageFilter(ft.Buffer(), "odom").add("base_link", 1.5, "float stamp")


def test_async_iteration_over_a_buffer():
    b = ft.Buffer()
    odom(b, 0.0)
    f = ft.MessageFilter(b, "odom")
    f.add("base_link", S(0.25), 1)
    f.add("base_link", S(0.75), 2)

    async def main():
        async def feed():
            await asyncio.sleep(0.01)
            odom(b, 1.0)

        feeder = asyncio.ensure_future(feed())
        got = []
        async for message, transform in f:
            got.append((message, transform.transform.x))
            if len(got) == 2:
                break
        await feeder
        return got

    got = asyncio.run(asyncio.wait_for(main(), timeout=30.0))
    assert got == [(1, pytest.approx(0.25)), (2, pytest.approx(0.75))]


def test_a_client_filter_through_the_daemon(client, daemon):
    odom(client, 0.0, 0.1)
    f = ft.MessageFilter(client, "odom", queue_size=5)
    f.add("base_link", S(0.5), "a")
    f.add("base_link", S(-1.0), "too old")

    async def main():
        async def feed():
            await asyncio.sleep(0.01)
            writer = ft.Client(service=daemon.root, timeout=5.0)
            odom(writer, 1.0)

        feeder = asyncio.ensure_future(feed())
        async for message, transform in f:
            await feeder
            return message, transform

    message, transform = asyncio.run(asyncio.wait_for(main(), timeout=30.0))
    assert message == "a" and transform.transform.x == pytest.approx(0.5)
    assert f.failures() == [("too old", "out_the_back")]
