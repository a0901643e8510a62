"""Buffer: every call of the issue, in process, with tf2's scenarios."""

import math
import threading

import pytest

import frametree as ft

S = ft.secs


@pytest.fixture
def b() -> ft.Buffer:
    """map -> odom -> base_link -> laser, and map -> dock; odom moves along x."""
    b = ft.Buffer()
    b.insert_static("map", "odom", ft.Se2(10.0, 0.0, 0.0))
    b.insert("odom", "base_link", S(1.0), ft.Se2(1.0, 0.0, 0.0))
    b.insert("odom", "base_link", S(2.0), ft.Se2(3.0, 0.0, math.pi / 2))
    b.insert_static("base_link", "laser", ft.Se2(0.5, 0.0, 0.0))
    b.insert_static("map", "dock", ft.Se2(0.0, 5.0, 0.0))
    return b


def test_the_issue_example():
    b = ft.Buffer()
    b.insert("odom", "base_link", 5, ft.Se2(2.0, 1.0, math.pi / 2))
    b.insert_static("base_link", "laser", ft.Se2(0.5, 0.0, 0.0))
    t = b.lookup("odom", "laser")
    assert (t.transform.x, t.transform.y) == (pytest.approx(2.0), pytest.approx(1.5))
    assert t.transform.theta == pytest.approx(math.pi / 2)
    assert t.stamp_ns == 5 and t.parent == "odom" and t.child == "laser"
    assert ft.secs(1.5) == 1_500_000_000


def test_lookup_latest_and_at_a_stamp_interpolates(b):
    latest = b.lookup("odom", "base_link")
    assert latest.stamp_ns == S(2.0) and latest.transform.x == pytest.approx(3.0)
    mid = b.lookup("odom", "base_link", at=S(1.5))
    assert mid.stamp_ns == S(1.5)
    assert mid.transform.approx_eq(ft.Se2(2.0, 0.0, math.pi / 4), 1e-12)
    # positional `at` too
    assert b.lookup("odom", "base_link", S(1.5)) == mid


def test_lookup_inverse_direction_and_common_ancestor(b):
    dock_from_laser = b.lookup("dock", "laser", S(2.0)).transform
    laser_from_dock = b.lookup("laser", "dock", S(2.0)).transform
    assert (dock_from_laser @ laser_from_dock).approx_eq(ft.Se2.identity(), 1e-12)
    expected = ft.Se2(0, 5, 0).inverse() @ ft.Se2(10, 0, 0) @ ft.Se2(3, 0, math.pi / 2) @ ft.Se2(0.5, 0, 0)
    assert dock_from_laser.approx_eq(expected, 1e-12)


def test_static_path_resolves_at_any_stamp(b):
    assert b.lookup("map", "dock", at=-(10**15)).transform.approx_eq(ft.Se2(0, 5, 0))
    assert b.lookup("map", "dock").stamp_ns == 0


def test_lookup_between(b):
    # Where base_link at 2 s is, seen from base_link at 1 s, through odom (fixed).
    r = b.lookup_between("base_link", S(1.0), "base_link", S(2.0), "odom")
    assert r.transform.approx_eq(ft.Se2(2.0, 0.0, math.pi / 2), 1e-12)
    assert r.parent == "base_link" and r.child == "base_link"
    assert b.lookup_between("base_link", None, "laser", None, "odom").stamp_ns == S(2.0)


def test_can_lookup(b):
    assert b.can_lookup("map", "laser")
    assert b.can_lookup("map", "laser", S(1.5))
    assert not b.can_lookup("map", "laser", S(3.0))
    assert not b.can_lookup("map", "nowhere")
    assert not b.can_lookup("map", "")


def test_chain(b):
    assert b.chain("dock", "laser") == ["laser", "base_link", "odom", "map", "dock"]
    assert b.chain("odom", "odom") == ["odom"]
    with pytest.raises(ft.UnknownFrameError):
        b.chain("map", "nowhere")


def test_latest_common_time(b):
    assert b.latest_common_time("map", "laser") == S(2.0)
    assert b.latest_common_time("map", "dock") == 0
    b.insert_static("other_root", "thing", ft.Se2())
    with pytest.raises(ft.NotConnectedError):
        b.latest_common_time("map", "thing")


def test_frames_and_clear(b):
    assert b.frames() == ["base_link", "dock", "laser", "map", "odom"]
    b.clear()
    # As tf2: every dynamic sample goes, static links stay, frames stay known.
    assert b.lookup("map", "dock").transform.approx_eq(ft.Se2(0.0, 5.0, 0.0))
    assert b.lookup("base_link", "laser").transform.approx_eq(ft.Se2(0.5, 0.0, 0.0))
    with pytest.raises(ft.NotConnectedError):
        b.lookup("odom", "base_link")
    b.insert("odom", "base_link", S(0.5), ft.Se2(1.0, 0.0, 0.0))
    assert b.lookup("odom", "base_link").stamp_ns == S(0.5)


def test_cache_duration_ns_prunes_and_refuses_too_old():
    b = ft.Buffer(cache_duration_ns=S(1.0))
    assert b.cache_duration_ns == S(1.0)
    b.insert("a", "b", S(10.0), ft.Se2())
    with pytest.raises(ft.InsertError) as e:
        b.insert("a", "b", S(8.0), ft.Se2())
    assert e.value.kind == "too_old" and e.value.stamp_ns == S(8.0)
    assert e.value.oldest_allowed_ns == S(9.0) and e.value.parent == "a" and e.value.child == "b"
    with pytest.raises(TypeError):
        ft.Buffer(cache_duration_ns=1.0)
    with pytest.raises(ValueError):
        ft.Buffer(cache_duration_ns=-1)


def test_a_reparent_is_refused_as_a_loop_and_changes_nothing(b):
    with pytest.raises(ft.InsertError) as e:
        b.insert_static("laser", "map", ft.Se2())
    assert e.value.kind == "loop" and e.value.parent == "laser" and e.value.child == "map"
    assert b.frames() == ["base_link", "dock", "laser", "map", "odom"]


def test_insert_errors_carry_their_kind():
    b = ft.Buffer()
    cases = [
        (("a", "a", 0, ft.Se2()), "self_transform", {"frame": "a"}),
        (("a", "", 0, ft.Se2()), "invalid_frame", {"frame": ""}),
        (("a", "b", 0, ft.Se2(math.nan, 0, 0)), "non_finite", {"parent": "a", "child": "b"}),
    ]
    for args, kind, attrs in cases:
        with pytest.raises(ft.InsertError) as e:
            b.insert(*args)
        assert e.value.kind == kind, str(e.value)
        for k, v in attrs.items():
            assert getattr(e.value, k) == v
        assert isinstance(e.value, ValueError) and isinstance(e.value, ft.Error)
    assert b.frames() == []


def test_readers_on_many_threads_share_one_buffer(b):
    failures = []

    def read():
        try:
            for _ in range(2000):
                assert b.lookup("map", "laser", S(1.5)).stamp_ns == S(1.5)
        except Exception as exc:  # pragma: no cover - reported below
            failures.append(exc)

    threads = [threading.Thread(target=read) for _ in range(4)]
    for t in threads:
        t.start()
    for i in range(200):
        b.insert("odom", "base_link", S(2.0) + i + 1, ft.Se2(3.0, 0.0, math.pi / 2))
    for t in threads:
        t.join()
    assert failures == []


def test_stamped_transform_value_type():
    t = ft.StampedTransform("a", "b", 7, ft.Se2(1, 2, 0.5))
    assert (t.parent, t.child, t.stamp_ns) == ("a", "b", 7)
    back = t.inverse()
    assert (back.parent, back.child) == ("b", "a")
    assert (back.transform @ t.transform).approx_eq(ft.Se2.identity(), 1e-12)
    assert t == ft.StampedTransform("a", "b", 7, ft.Se2(1, 2, 0.5)) and t != back
    assert "stamp_ns=7" in repr(t)
