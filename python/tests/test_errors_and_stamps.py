"""The exception classes (one per LookupError kind, with the data as attributes) and stamps as
int nanoseconds everywhere: a float where a stamp is expected is a TypeError."""

import builtins

import numpy as np
import pytest

import frametree as ft

S = ft.secs


@pytest.fixture
def b() -> ft.Buffer:
    b = ft.Buffer()
    b.insert("odom", "base_link", S(1.0), ft.Se2(1, 0, 0))
    b.insert("odom", "base_link", S(2.0), ft.Se2(2, 0, 0))
    b.insert_static("base_link", "laser", ft.Se2(0.5, 0, 0))
    b.insert("elsewhere", "thing", S(1.0), ft.Se2())
    return b


def test_hierarchy():
    for cls in [ft.InvalidFrameError, ft.UnknownFrameError, ft.NotConnectedError, ft.ExtrapolationError, ft.LoopError]:
        assert issubclass(cls, ft.LookupError) and issubclass(cls, ft.Error)
    assert issubclass(ft.LookupError, builtins.LookupError)
    assert issubclass(ft.InvalidFrameError, ValueError)
    assert issubclass(ft.NotAvailableError, TimeoutError) and issubclass(ft.DaemonTimeoutError, TimeoutError)
    assert issubclass(ft.DaemonUnavailableError, ft.DaemonError) and issubclass(ft.DaemonUnavailableError, ConnectionError)
    for cls in [ft.ProtocolError, ft.ExhaustedError, ft.BackpressureError, ft.DaemonTimeoutError]:
        assert issubclass(cls, ft.DaemonError)
    assert not issubclass(ft.InsertError, ft.LookupError)


def test_extrapolation_past_and_future_with_data(b):
    with pytest.raises(ft.ExtrapolationError) as e:
        b.lookup("odom", "laser", at=S(3.0))
    err = e.value
    assert err.kind == "future" and err.child == "base_link" and err.parent == "odom"
    assert (err.requested_ns, err.oldest_ns, err.newest_ns) == (S(3.0), S(1.0), S(2.0))
    assert "after the newest sample" in str(err)
    with pytest.raises(ft.ExtrapolationError) as e:
        b.lookup("odom", "laser", at=S(0.5))
    assert e.value.kind == "past" and e.value.requested_ns == S(0.5)


def test_extrapolation_single_sample(b):
    with pytest.raises(ft.ExtrapolationError) as e:
        b.lookup("elsewhere", "thing", at=S(2.0))
    assert e.value.kind == "single_sample" and e.value.oldest_ns == e.value.newest_ns == S(1.0)


def test_unknown_not_connected_invalid(b):
    with pytest.raises(ft.UnknownFrameError) as e:
        b.lookup("odom", "nowhere")
    assert e.value.frame == "nowhere"
    with pytest.raises(ft.NotConnectedError) as e:
        b.lookup("laser", "thing")
    err = e.value
    assert (err.target, err.source, err.target_root, err.source_root) == ("laser", "thing", "odom", "elsewhere")
    for bad in ["", "/odom", "has space", "x" * 1000]:
        with pytest.raises(ft.InvalidFrameError) as e:
            b.lookup("odom", bad)
        assert e.value.frame == bad and e.value.reason
    # caught by the base class and by the builtin
    with pytest.raises(builtins.LookupError):
        b.lookup("odom", "nowhere")


def test_loop_error_class_carries_its_data():
    # A loop can only arise from out-of-order history in the Rust buffer; the class is checked here.
    err = ft.LoopError("loop", frame="a", at_ns=5)
    assert isinstance(err, ft.LookupError) and err.frame == "a" and err.at_ns == 5


def test_float_where_a_stamp_is_expected_is_a_type_error(b):
    for call in [
        lambda: b.lookup("odom", "laser", at=1.0),
        lambda: b.lookup("odom", "laser", 1.5),
        lambda: b.insert("odom", "base_link", 3.0, ft.Se2()),
        lambda: b.can_lookup("odom", "laser", 1.0),
        lambda: b.chain("odom", "laser", 2.0),
        lambda: b.lookup_between("odom", 1.0, "laser", None, "odom"),
        lambda: b.lookup("odom", "laser", at=np.float64(1.0)),
        lambda: b.lookup("odom", "laser", at=True),
        lambda: b.lookup("odom", "laser", at="1"),
        lambda: ft.StampedTransform("a", "b", 1.0, ft.Se2()),
        lambda: b.lookup_many("odom", "laser", np.array([1.0, 2.0])),
        lambda: b.lookup_many("odom", "laser", [1.5]),
    ]:
        with pytest.raises(TypeError):
            call()
    assert b.frames() == ["base_link", "elsewhere", "laser", "odom", "thing"]
    # an int of any kind works
    assert b.lookup("odom", "laser", at=np.int64(S(1.5))).stamp_ns == S(1.5)
    with pytest.raises(OverflowError):
        b.lookup("odom", "laser", at=2**64)


def test_secs_and_now():
    assert ft.secs(1.5) == 1_500_000_000 and isinstance(ft.secs(1.5), int)
    assert ft.secs(-0.25) == -250_000_000 and ft.secs(0.0000000006) == 1
    assert ft.secs(2) == 2_000_000_000
    for bad in [float("nan"), float("inf"), 1e12]:
        with pytest.raises(ValueError):
            ft.secs(bad)
    import time

    assert abs(ft.now_ns() - time.time_ns()) < ft.secs(5.0)
