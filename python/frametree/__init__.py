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
Velocities: ``Buffer.lookup_velocity(tracking, observation, at=None, interval_ns=...)`` and the
same on ``Client`` return a ``Velocity`` (``.vx .vy .omega .stamp_ns``), tf2's ``lookupVelocity``.
``MessageFilter(source, target, queue_size, timeout_s)`` holds messages until their transform
can be looked up (``tf2_ros.MessageFilter``): ``add``, ``poll``, ``failures``, ``wait``, and
``async for message, transform in filter``.

Everything is the Rust crate ``frametree`` underneath: the same walk, the same errors.
"""

import asyncio as _asyncio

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
    Velocity,
    now_ns,
    secs,
)
from ._native import MessageFilter as _NativeMessageFilter


class MessageFilter(_NativeMessageFilter):
    """Holds messages until their transform can be looked up (``tf2_ros.MessageFilter``).

    ``MessageFilter(source, target, queue_size=0, timeout_s=None, tolerance_ns=0)`` with a
    ``Buffer`` or a ``Client`` as the source. ``add(frame_id, stamp_ns, message)``; ``poll()``
    returns the ``(message, StampedTransform)`` pairs ready now, in the order added;
    ``failures()`` the ``(message, reason)`` pairs given up since the last call; ``wait(timeout)``
    blocks (GIL released) until something is ready. ``async for message, transform in filter``
    waits without blocking the event loop: on a ``Client`` it wakes on the daemon's change
    announcements (the waiting itself runs in the loop's default executor), on a ``Buffer`` it
    looks again every 0.5-10 ms.
    """

    def __aiter__(self) -> "MessageFilter":
        return self

    async def __anext__(self) -> "tuple[object, StampedTransform]":
        loop = _asyncio.get_running_loop()
        pause = 0.0005
        while True:
            seen = self._generation()
            item = self._take_one()
            if item is not None:
                return item
            wait = self._next_wait_s()
            if seen is None:
                await _asyncio.sleep(min(pause, wait))
                pause = min(pause * 2, 0.01)
            else:
                await loop.run_in_executor(None, self._wait_change, seen, wait)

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
    "MessageFilter",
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
    "Velocity",
    "now_ns",
    "secs",
]

