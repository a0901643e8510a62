"""frametree: a tf-like frame tree for planar (SE(2)) robots, from Python.

In process::

    import frametree as ft
    b = ft.Buffer()
    b.insert("odom", "base_link", ft.secs(1.0), ft.Se2(2.0, 1.0, 0.0))
    b.insert_static("base_link", "laser", ft.Se2(0.5, 0.0, 0.0))
    t = b.lookup("odom", "laser")          # latest; or at=stamp_ns (an int)
    t.transform.x, t.transform.y, t.transform.theta, t.stamp_ns

Through the daemon (``frametree serve``): ``Client`` has the same lookups, plus waits that
honour their timeout (``wait_for`` releases the GIL, ``wait_for_async`` is an asyncio
awaitable), ``Publisher`` pushes updates and ``Client.stream`` opens a ``PoseStream``.

``lookup(target, source)`` returns ``target_from_source``: the pose of ``source`` in
``target``. Stamps are int nanoseconds everywhere (``secs(1.5) == 1_500_000_000``); a float
where a stamp is expected is a ``TypeError``. Timeouts are seconds, as in the rest of Python.
Errors are subclasses of ``frametree.Error``; see ``frametree._errors``.

A recording (a ROS 2 bag, or ``frametree record``'s MCAP file) loads into a ``Buffer`` that
keeps all of it: ``b = ft.load_bag("run.mcap"); b.lookup("map", "base_link", at=stamp_ns)``.

Everything is the Rust crate ``frametree`` underneath: the same walk, the same errors.
"""

from ._errors import (
    BackpressureError,
    DaemonError,
    DaemonTimeoutError,
    DaemonUnavailableError,
    Error,
    ExhaustedError,
    ForbiddenError,
    ExtrapolationError,
    InsertError,
    InvalidFrameError,
    LookupError,
    LoopError,
    NotAvailableError,
    NotConnectedError,
    NotPersistedError,
    ProtocolError,
    RefusedError,
    UnknownFrameError,
)
from ._native import (
    Buffer,
    Client,
    PoseStream,
    Publisher,
    Se2,
    StampedTransform,
    load_bag,
    now_ns,
    secs,
)

# `LookupError` is left out of `from frametree import *`, so that it never shadows the builtin
# there; `frametree.LookupError` is a subclass of the builtin anyway.
__all__ = [
    "BackpressureError",
    "Buffer",
    "Client",
    "DaemonError",
    "DaemonTimeoutError",
    "DaemonUnavailableError",
    "Error",
    "ExhaustedError",
    "ForbiddenError",
    "ExtrapolationError",
    "InsertError",
    "InvalidFrameError",
    "LoopError",
    "NotAvailableError",
    "NotConnectedError",
    "NotPersistedError",
    "PoseStream",
    "ProtocolError",
    "Publisher",
    "RefusedError",
    "Se2",
    "StampedTransform",
    "UnknownFrameError",
    "load_bag",
    "now_ns",
    "secs",
]

