"""Se2: construction, the group law through `@` and `inverse`, `matrix()`, comparisons."""

import math
import pickle

import numpy as np
import pytest

import frametree as ft


def test_fields_and_defaults():
    t = ft.Se2(1.0, 2.0, 0.5)
    assert (t.x, t.y, t.theta) == (1.0, 2.0, pytest.approx(0.5))
    assert t.cos == pytest.approx(math.cos(0.5)) and t.sin == pytest.approx(math.sin(0.5))
    assert ft.Se2() == ft.Se2.identity() == ft.Se2(0.0, 0.0, 0.0)


def test_theta_is_normalised_into_minus_pi_pi():
    assert ft.Se2(0, 0, 3 * math.pi / 2).theta == pytest.approx(-math.pi / 2)
    assert ft.Se2(0, 0, -math.pi).theta == pytest.approx(math.pi)


def test_composition_and_inverse():
    a_from_b = ft.Se2(1.0, 0.0, math.pi / 2)
    b_from_c = ft.Se2(2.0, 0.0, 0.0)
    a_from_c = a_from_b @ b_from_c
    assert a_from_c.approx_eq(ft.Se2(1.0, 2.0, math.pi / 2), 1e-12)
    assert (a_from_b @ a_from_b.inverse()).approx_eq(ft.Se2.identity(), 1e-12)
    assert (a_from_b.inverse() @ a_from_c).approx_eq(b_from_c, 1e-12)
    # associativity near +-pi
    x, y, z = ft.Se2(0.3, -1, 3.1), ft.Se2(-2, 0.5, -3.1), ft.Se2(1, 1, 3.14159)
    assert ((x @ y) @ z).approx_eq(x @ (y @ z), 1e-12)


def test_matmul_with_other_types_is_a_type_error():
    with pytest.raises(TypeError):
        ft.Se2() @ 3  # type: ignore[operator]


def test_matrix_is_a_3x3_numpy_array_consistent_with_composition():
    a, b = ft.Se2(1.0, 2.0, 0.7), ft.Se2(-0.5, 0.25, -2.0)
    m = a.matrix()
    assert isinstance(m, np.ndarray) and m.shape == (3, 3) and m.dtype == np.float64
    c, s = math.cos(0.7), math.sin(0.7)
    np.testing.assert_allclose(m, [[c, -s, 1.0], [s, c, 2.0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(a.matrix() @ b.matrix(), (a @ b).matrix(), atol=1e-12)
    px, py = a.transform_point(1.0, 0.0)
    np.testing.assert_allclose(m @ [1.0, 0.0, 1.0], [px, py, 1.0], atol=1e-15)


def test_interpolate_end_points_and_shortest_arc():
    a, b = ft.Se2(0, 0, 3.0), ft.Se2(2, 0, -3.0)
    assert a.interpolate(b, 0.0).approx_eq(a) and a.interpolate(b, 1.0).approx_eq(b)
    mid = a.interpolate(b, 0.5)
    assert mid.x == pytest.approx(1.0) and abs(mid.theta) == pytest.approx(math.pi)


def test_equality_repr_pickle():
    t = ft.Se2(1.0, -2.0, 0.25)
    assert t == ft.Se2(1.0, -2.0, 0.25) and t != ft.Se2(1.0, -2.0, 0.2500001)
    assert t != "Se2"
    assert repr(t) == "Se2(x=1.0, y=-2.0, theta=0.25)"
    assert pickle.loads(pickle.dumps(t)).approx_eq(t, 1e-15)
