"""Velocity lookups from Python, in process and through a daemon: a robot on an arc
(v = 0.5 m/s, omega = 0.3 rad/s, 100 Hz), the window's edges and the errors."""

import math

import pytest

import frametree as ft

S = ft.secs
V, OMEGA, THETA0 = 0.5, 0.3, 0.4
MAP_ANGLE = 0.7


def pose(t: float) -> ft.Se2:
    theta = THETA0 + OMEGA * t
    r = V / OMEGA
    return ft.Se2(r * (math.sin(theta) - math.sin(THETA0)), -r * (math.cos(theta) - math.cos(THETA0)), theta)


def drive(target, seconds: int = 2) -> None:
    target.insert_static("map", "odom", ft.Se2(1.0, 2.0, MAP_ANGLE))
    for i in range(seconds * 100 + 1):
        target.insert("odom", "base_link", i * 10_000_000, pose(i / 100))


def test_buffer_velocity_matches_the_arc():
    b = ft.Buffer()
    drive(b)
    v = b.lookup_velocity("base_link", "odom", at=S(1.0), interval_ns=100_000_000)
    theta = THETA0 + OMEGA * 1.0
    assert v.vx == pytest.approx(V * math.cos(theta), abs=1e-4)
    assert v.vy == pytest.approx(V * math.sin(theta), abs=1e-4)
    assert v.omega == pytest.approx(OMEGA, abs=1e-6)
    assert v.stamp_ns == S(1.0)
    assert (v.start_ns, v.end_ns) == (S(0.95), S(1.05))
    assert (v.tracking, v.observation, v.reference) == ("base_link", "odom", "odom")


def test_reference_frames_and_points():
    b = ft.Buffer()
    drive(b)
    own = b.lookup_velocity("base_link", "odom", at=S(1.0), reference="base_link")
    assert (own.vx, own.vy) == (pytest.approx(V, abs=1e-4), pytest.approx(0.0, abs=1e-4))
    ahead = b.lookup_velocity("base_link", "odom", at=S(1.0), reference="base_link", point=(0.4, 0.0))
    assert ahead.vy == pytest.approx(OMEGA * 0.4, abs=1e-4)
    from_map = b.lookup_velocity("base_link", "map", at=S(1.0))
    heading = THETA0 + OMEGA * 1.0 + MAP_ANGLE
    assert from_map.vx == pytest.approx(V * math.cos(heading), abs=1e-4)
    assert from_map.vy == pytest.approx(V * math.sin(heading), abs=1e-4)


def test_window_edges_and_errors():
    b = ft.Buffer()
    drive(b)
    latest = b.lookup_velocity("base_link", "odom")
    assert (latest.start_ns, latest.end_ns) == (S(1.9), S(2.0))
    with pytest.raises(ft.ExtrapolationError) as past_the_data:
        b.lookup_velocity("base_link", "odom", at=S(3.0))
    assert past_the_data.value.kind == "future"
    with pytest.raises(ft.ExtrapolationError) as short:
        b.lookup_velocity("base_link", "odom", at=S(1.0), interval_ns=S(5.0))
    assert short.value.kind == "short_data"
    assert (short.value.oldest_ns, short.value.newest_ns) == (0, S(2.0))
    with pytest.raises(ValueError):
        b.lookup_velocity("base_link", "odom", interval_ns=0)
    with pytest.raises(TypeError):
        b.lookup_velocity("base_link", "odom", interval_ns=0.1)
    with pytest.raises(ft.UnknownFrameError):
        b.lookup_velocity("nowhere", "odom")


def test_client_velocity_equals_the_buffers(client):
    b = ft.Buffer()
    drive(b)
    drive(client)
    for at in (None, S(0.01), S(1.234)):
        mine, theirs = b.lookup_velocity("base_link", "map", at=at), client.lookup_velocity("base_link", "map", at=at)
        assert (theirs.vx, theirs.vy, theirs.omega, theirs.stamp_ns) == (mine.vx, mine.vy, mine.omega, mine.stamp_ns)
    with pytest.raises(ft.ExtrapolationError):
        client.lookup_velocity("base_link", "odom", at=S(9.0))
