"""lookup_many over a numpy array of stamps: an N×3 array of (x, y, theta)."""

import math

import numpy as np
import pytest

import frametree as ft

S = ft.secs


@pytest.fixture
def b() -> ft.Buffer:
    b = ft.Buffer()
    for i in range(11):
        b.insert("odom", "base_link", S(i), ft.Se2(float(i), 0.0, 0.1 * i))
    b.insert_static("base_link", "laser", ft.Se2(0.5, 0.0, 0.0))
    return b


def test_matches_one_lookup_per_stamp(b):
    stamps = np.linspace(0, S(10), 101).astype(np.int64)
    poses = b.lookup_many("odom", "laser", stamps)
    assert isinstance(poses, np.ndarray) and poses.shape == (101, 3) and poses.dtype == np.float64
    for stamp, row in zip(stamps, poses):
        t = b.lookup("odom", "laser", at=int(stamp)).transform
        np.testing.assert_allclose(row, [t.x, t.y, t.theta], atol=1e-12)
    np.testing.assert_allclose(poses[50], [5.0 + 0.5 * math.cos(0.5), 0.5 * math.sin(0.5), 0.5], atol=1e-12)


def test_other_integer_arrays_and_lists(b):
    expected = b.lookup_many("odom", "laser", np.array([S(1), S(2)], dtype=np.int64))
    np.testing.assert_array_equal(b.lookup_many("odom", "laser", [S(1), S(2)]), expected)
    small = np.array([0, 1], dtype=np.int32)
    assert b.lookup_many("odom", "laser", small).shape == (2, 3)
    assert b.lookup_many("odom", "laser", np.array([], dtype=np.int64)).shape == (0, 3)
    with pytest.raises(ValueError):
        b.lookup_many("odom", "laser", np.zeros((2, 2), dtype=np.int64))


def test_errors_raise_or_fill_nan(b):
    stamps = np.array([S(1), S(20), S(2)], dtype=np.int64)
    with pytest.raises(ft.ExtrapolationError) as e:
        b.lookup_many("odom", "laser", stamps)
    assert e.value.requested_ns == S(20)
    poses = b.lookup_many("odom", "laser", stamps, on_error="nan")
    assert np.isnan(poses[1]).all() and not np.isnan(poses[[0, 2]]).any()
    with pytest.raises(ValueError):
        b.lookup_many("odom", "laser", stamps, on_error="ignore")
