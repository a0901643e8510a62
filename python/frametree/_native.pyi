"""Type stubs of the native module ``frametree._native`` (re-exported by ``frametree``).

Stamps are int nanoseconds (``secs(1.5) == 1_500_000_000``); ``at=None`` means the latest time
the whole path has data for. Timeouts are seconds. A float where a stamp is expected raises
``TypeError``.
"""

from __future__ import annotations

import os
from typing import Iterator, Literal, Optional, Sequence, SupportsIndex, Union, final

from typing_extensions import Self, disjoint_base

import numpy as np
import numpy.typing as npt

__all__ = [
    "Se2",
    "StampedTransform",
    "Buffer",
    "Client",
    "Publisher",
    "PoseStream",
    "Velocity",
    "MessageFilter",
    "secs",
    "now_ns",
    "load_bag",
    "_resolve_future",
    "_rust_buffer_lookup_ns",
    "_rust_client_lookup_ns",
]

_Stamp = SupportsIndex
"""An int of nanoseconds (``int``, ``numpy.int64``...); never a float."""

_Stamps = Union[npt.NDArray[np.integer], Sequence[int]]
"""A 1-D array (or sequence) of int nanoseconds."""

_OnError = Literal["raise", "nan"]

def secs(seconds: float) -> int:
    """Seconds to int nanoseconds, rounded to the nearest: `secs(1.5) == 1_500_000_000`.

    Raises ``ValueError`` for NaN, infinities and values beyond the int64 range.
    """

def now_ns() -> int:
    """The system clock now, in int nanoseconds since the Unix epoch (the stamp publishers use by
    default).
    """

@final
class Se2:
    """A rigid motion of the plane: a rotation by ``theta`` followed by the translation
    ``(x, y)``. With ``a_from_b`` naming, ``a_from_c = a_from_b @ b_from_c``.

    ``theta`` is in (-pi, pi]; the rotation is stored as (cos, sin), so composing never drifts.
    Equality (``==``) is exact; compare results of arithmetic with ``approx_eq``.
    """

    def __new__(cls, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> Self: ...
    @staticmethod
    def identity() -> Se2:
        """The identity: no rotation, no translation."""
    @staticmethod
    def from_cos_sin(x: float, y: float, cos: float, sin: float) -> Se2:
        """From a translation and the cosine and sine of the angle (normalised)."""
    @property
    def x(self) -> float:
        """The translation's x."""
    @property
    def y(self) -> float:
        """The translation's y."""
    @property
    def theta(self) -> float:
        """The angle in radians, in (-pi, pi]."""
    @property
    def cos(self) -> float:
        """cos(theta)."""
    @property
    def sin(self) -> float:
        """sin(theta)."""
    def inverse(self) -> Se2:
        """``b_from_a`` for ``a_from_b``: ``t @ t.inverse()`` is the identity."""
    def __rmatmul__(self, other: Se2, /) -> Se2: ...
    def __matmul__(self, other: Se2, /) -> Se2:
        """Composition: ``a_from_b @ b_from_c == a_from_c``."""
    def matrix(self) -> npt.NDArray[np.float64]:
        """The 3x3 homogeneous matrix ``[[c, -s, x], [s, c, y], [0, 0, 1]]`` as a numpy array."""
    def transform_point(self, x: float, y: float) -> tuple[float, float]:
        """The point ``(x, y)`` of the source frame, expressed in the target frame."""
    def interpolate(self, other: Se2, s: float) -> Se2:
        """The motion a fraction ``s`` of the way from ``self`` to ``other`` (0: self, 1: other):
        translation linear, rotation along the shortest arc, as lookups interpolate.
        """
    def approx_eq(self, other: Se2, eps: float = 1e-9) -> bool:
        """Whether the translations differ by at most ``eps`` and the angles by at most ``eps``
        radians.
        """
    def __eq__(self, other: object, /) -> bool: ...
    def __ne__(self, other: object, /) -> bool: ...

@final
class StampedTransform:
    """``parent_from_child`` at ``stamp_ns``: the pose of ``child`` in ``parent``. A lookup of
    ``(target, source)`` returns one with ``parent == target`` and ``child == source``, and the
    stamp actually used (for ``at=None``: the latest common time).
    """

    def __new__(cls, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> Self: ...
    @property
    def parent(self) -> str:
        """The frame the transform maps into (a lookup's target)."""
    @property
    def child(self) -> str:
        """The frame the transform maps from (a lookup's source)."""
    @property
    def stamp_ns(self) -> int:
        """When it holds, int nanoseconds."""
    @property
    def transform(self) -> Se2:
        """``parent_from_child``."""
    def inverse(self) -> StampedTransform:
        """The same transform seen the other way: ``child_from_parent``."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class Buffer:
    """The in-process frame tree: time-stamped SE(2) links between named frames.

    ``lookup(target, source)`` returns ``target_from_source`` (the pose of ``source`` in
    ``target``), composing and inverting the links on the path, interpolating between stamps
    and never extrapolating. Stamps are int nanoseconds; ``at=None`` means the latest time the
    whole path has data for (tf2's "time 0").

    Safe to share between threads: readers never block each other or a writer.
    """

    def __new__(
        cls,
        cache_duration_ns: Optional[_Stamp] = None, max_samples_per_link: Optional[int] = None
    ) -> Self: ...
    @property
    def cache_duration_ns(self) -> int:
        """The cache duration, int nanoseconds."""
    def insert(self, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> None:
        """Stores ``parent_from_child = transform`` at ``stamp_ns`` (a dynamic link's sample).
        Raises ``InsertError`` (nothing stored) for invalid ids, a self link, NaN/inf, a stamp
        older than the cache keeps, or a loop.
        """
    def insert_static(self, parent: str, child: str, transform: Se2) -> None:
        """Stores a static link: one value valid at every stamp."""
    def lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> StampedTransform:
        """The pose of ``source`` in ``target`` at ``at`` (int ns, or ``None`` for the latest).
        Raises a ``frametree.LookupError`` subclass when it cannot be computed.
        """
    def lookup_between(
        self, target: str, target_at: Optional[_Stamp], source: str, source_at: Optional[_Stamp], fixed: str
    ) -> StampedTransform:
        """tf2's time travel: the pose of ``source`` at ``source_at`` in ``target`` at
        ``target_at``, through ``fixed``, a frame that does not move between the two times.
        """
    def lookup_velocity(
        self,
        tracking: str,
        observation: str,
        at: Optional[_Stamp] = None,
        interval_ns: Optional[_Stamp] = None,
        reference: Optional[str] = None,
        point: Optional[tuple[float, float]] = None,
        point_frame: Optional[str] = None,
    ) -> Velocity:
        """The velocity of ``tracking`` seen from ``observation`` (tf2's ``lookupVelocity``): the
        finite difference over ``interval_ns`` around ``at``, in ``reference``'s axes (default:
        ``observation``), of the point ``point`` of ``point_frame`` (default: ``tracking``'s
        origin). Raises ``ExtrapolationError`` past the data (``kind="short_data"`` when the
        data spans less than the interval).
        """
    def can_lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> bool:
        """Whether ``lookup`` would succeed now (never raises for a failed lookup)."""
    def chain(self, target: str, source: str, at: Optional[_Stamp] = None) -> list[str]:
        """The frames the lookup passes through, from ``source`` up to the common ancestor and
        down to ``target``, both included.
        """
    def latest_common_time(self, target: str, source: str) -> int:
        """The latest stamp at which every dynamic link of the path has data (0 for a path of
        static links only), int ns.
        """
    def frames(self) -> list[str]:
        """Every frame named by a link, sorted."""
    def clear(self) -> None:
        """Drops every dynamic sample, as tf2's ``clear``: static links stay, and frames stay known
        (a lookup through a cleared link raises ``NotConnectedError``).
        """
    def lookup_many(
        self, target: str, source: str, stamps: _Stamps, on_error: _OnError = "raise"
    ) -> npt.NDArray[np.float64]:
        """One lookup per stamp (a 1-D integer array of ns): an N×3 float array of
        (x, y, theta). ``on_error="raise"`` raises the first failure; ``"nan"`` fills its row
        with NaN. Releases the GIL for the batch.
        """

@final
class Client:
    """A connection to the frametree daemon of one service root (``service=None``: the
    ``FRAMETREE_SERVICE`` environment variable, or ``"frametree"``).

    The same lookups as ``Buffer``, with the same exceptions, plus ``DaemonError`` subclasses
    for the transport; ``timeout`` (seconds) bounds each call. It connects on the first call and
    reconnects by itself after a daemon restart. Usable from any thread; every call that may
    wait for the daemon releases the GIL.
    """

    def __new__(cls, service: Optional[str] = None, timeout: float = 1.0) -> Self: ...
    @property
    def service(self) -> str:
        """The service root."""
    @property
    def timeout(self) -> float:
        """The timeout of one call, seconds."""
    def hello(self) -> None:
        """Checks that a daemon serves the root and speaks this protocol version."""
    def lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> StampedTransform:
        """The pose of ``source`` in ``target`` at ``at`` (int ns, or ``None`` for the latest),
        as ``Buffer.lookup`` answers it, from the daemon's tree.
        """
    def lookup_between(
        self, target: str, target_at: Optional[_Stamp], source: str, source_at: Optional[_Stamp], fixed: str
    ) -> StampedTransform:
        """As ``Buffer.lookup_between``."""
    def lookup_velocity(
        self,
        tracking: str,
        observation: str,
        at: Optional[_Stamp] = None,
        interval_ns: Optional[_Stamp] = None,
        reference: Optional[str] = None,
        point: Optional[tuple[float, float]] = None,
        point_frame: Optional[str] = None,
    ) -> Velocity:
        """The velocity of ``tracking`` seen from ``observation`` (tf2's ``lookupVelocity``): the
        finite difference over ``interval_ns`` around ``at``, in ``reference``'s axes (default:
        ``observation``), of the point ``point`` of ``point_frame`` (default: ``tracking``'s
        origin). Raises ``ExtrapolationError`` past the data (``kind="short_data"`` when the
        data spans less than the interval).
        """
    def can_lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> bool:
        """Whether ``lookup`` would succeed now: never raises for a failed lookup, only a
        ``DaemonError`` when the daemon cannot be asked.
        """
    def chain(self, target: str, source: str, at: Optional[_Stamp] = None) -> list[str]:
        """As ``Buffer.chain``."""
    def latest_common_time(self, target: str, source: str) -> int:
        """As ``Buffer.latest_common_time``: the stamp a lookup at ``None`` resolves to."""
    def frames(self) -> list[str]:
        """The frames in the daemon's tree, sorted."""
    def clear(self, dynamic_only: bool = False) -> int:
        """As tf2's ``clear()``, in the daemon: drops every link, or with ``dynamic_only`` only the
        dynamic samples (statics stay). The number of links changed.
        """
    def insert(self, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> None:
        """Stores a dynamic sample in the daemon and returns once it is stored (raises
        ``InsertError`` if refused). For a stream of updates use a ``Publisher``.
        """
    def insert_static(self, parent: str, child: str, transform: Se2) -> None:
        """Stores a static link in the daemon (which saves it to its state file, if it has one)
        and returns once it is stored.
        """
    def lookup_many(
        self, target: str, source: str, stamps: _Stamps, on_error: _OnError = "raise"
    ) -> npt.NDArray[np.float64]:
        """As ``Buffer.lookup_many``, one daemon lookup per stamp."""
    def wait_for(
        self, target: str, source: str, at: Optional[_Stamp] = None, timeout: float = 1.0
    ) -> StampedTransform:
        """Blocks until ``target`` <- ``source`` can be looked up at ``at``, for at most
        ``timeout`` seconds, and returns it (tf2's ``waitForTransform``). The GIL is released
        while it waits and Ctrl-C interrupts it. Raises ``NotAvailableError`` (a
        ``TimeoutError``, with the last reason as ``.last``) when the time is up.
        """
    async def wait_for_async(
        self, target: str, source: str, at: Optional[_Stamp] = None, timeout: float = 1.0
    ) -> StampedTransform:
        """``wait_for`` as an asyncio awaitable: ``await client.wait_for_async(...)``. The wait
        runs on the client's waiter thread, so the event loop never blocks; cancelling the
        awaitable (e.g. by ``asyncio.wait_for``) ends the wait.
        """
    def stream(self, target: str, source: str) -> PoseStream:
        """Opens the pose stream of ``source`` in ``target``: the daemon pushes the pose whenever a
        link on the path changes. The stream belongs to the calling thread.
        """

@final
class Publisher:
    """Pushes transforms to the daemon of ``service`` (``None``: ``FRAMETREE_SERVICE`` or
    ``"frametree"``); a send waits at most ``timeout`` seconds for room in the daemon's queue,
    then raises ``BackpressureError`` (not delivered). Nothing is lost silently: a send that
    returns was delivered to the daemon's queue; ``flush()`` returns once the daemon applied it.

    Belongs to the thread that made it.
    """

    def __new__(cls, service: Optional[str] = None, timeout: float = 0.5) -> Self: ...
    @property
    def id(self) -> int:
        """This publisher's id, as the daemon's statistics show it."""
    @property
    def batches_sent(self) -> int:
        """Batches sent so far."""
    def send(self, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> None:
        """Sends ``parent_from_child = transform`` at ``stamp_ns`` (a dynamic sample). Raises
        ``InsertError`` before sending when the daemon would refuse it.
        """
    def send_batch(self, batch: Sequence[StampedTransform]) -> None:
        """Sends dynamic samples (``StampedTransform`` objects) as one batch: all or nothing."""
    def send_static(self, parent: str, child: str, transform: Se2) -> None:
        """Sends a static link. The daemon stores it without answering; use
        ``Client.insert_static`` to know when one is stored.
        """
    def flush(self) -> None:
        """Returns once the daemon has applied every batch sent so far."""

@final
class PoseStream:
    """The poses of ``source`` in ``target``, from ``Client.stream``. ``latest()`` reads the newest
    without a round trip; ``wait_next(timeout)`` and iteration (``for t in stream``) wait for the
    next one. A reader that falls behind skips poses (``skipped`` counts them): it only ever
    wants the newest. Belongs to the thread that opened it.
    """

    @property
    def target(self) -> str:
        """The target frame."""
    @property
    def source(self) -> str:
        """The source frame."""
    @property
    def skipped(self) -> int:
        """Poses skipped because newer ones came before they were read."""
    @property
    def received(self) -> int:
        """Poses read so far."""
    @property
    def sequence(self) -> int:
        """The daemon's sequence number of the latest pose read."""
    def latest(self) -> Optional[StampedTransform]:
        """The newest pose, without a round trip: ``None`` until the daemon published one. When the
        newest news is that the pose cannot be computed, that ``LookupError``.
        """
    def wait_next(self, timeout: float = 1.0) -> StampedTransform:
        """Waits at most ``timeout`` seconds for a pose newer than any read so far. Raises
        ``DaemonTimeoutError`` (a ``TimeoutError``) when none came.
        """
    def __iter__(self) -> Iterator[StampedTransform]: ...
    def __next__(self) -> StampedTransform: ...

def load_bag(path: Union[str, os.PathLike[str]], *, topics: Optional[Sequence[str]] = None, project: bool = False) -> Buffer:
    """Reads the ``tf2_msgs/msg/TFMessage`` topics of an MCAP file (default ``/tf`` and
    ``/tf_static``) into a new ``Buffer`` whose cache spans the whole bag, so lookups at any
    stamp of the recording answer. Tilted transforms are skipped unless ``project``; each
    problem of the file (a broken message or chunk, a truncated end) is a ``RuntimeWarning``
    naming the file and offset, and the rest is loaded. The GIL is released while reading.

    Raises ``OSError`` when the file cannot be read, ``ValueError`` when it is not MCAP.
    """
    ...

def _resolve_future(future: object, ok: bool, value: object) -> None: ...
def _rust_buffer_lookup_ns(buffer: Buffer, target: str, source: str, stamps: Sequence[int], n: int) -> float: ...
def _rust_client_lookup_ns(client: Client, target: str, source: str, at: Optional[_Stamp], n: int) -> float: ...

@final
class Velocity:
    """The velocity of ``tracking`` seen from ``observation``, with its components in
    ``reference``'s axes: ``vx``, ``vy`` (m/s), ``omega`` (rad/s), over the window
    ``[start_ns, end_ns]`` centred on ``stamp_ns``.
    """

    @property
    def vx(self) -> float:
        """Along the reference frame's x axis, m/s."""
    @property
    def vy(self) -> float:
        """Along the reference frame's y axis, m/s."""
    @property
    def omega(self) -> float:
        """Turn rate, rad/s, counter-clockwise positive."""
    @property
    def stamp_ns(self) -> int:
        """The window's centre, int ns."""
    @property
    def start_ns(self) -> int:
        """The window's start, int ns."""
    @property
    def end_ns(self) -> int:
        """The window's end, int ns."""
    @property
    def tracking(self) -> str:
        """The frame whose motion is measured."""
    @property
    def observation(self) -> str:
        """The frame it is seen from."""
    @property
    def reference(self) -> str:
        """The frame whose axes the components are in."""

_Reason = Literal["queue_full", "out_the_back", "no_transform", "empty_frame_id", "invalid_frame_id"]

@disjoint_base
class MessageFilter:
    """Holds messages until their transform can be looked up (``tf2_ros.MessageFilter``).

    ``add(frame_id, stamp_ns, message)``; ``poll()`` returns ``(message, StampedTransform)``
    pairs of the messages ready now (``target <- frame_id`` at their stamp), in the order
    added; ``failures()`` the ``(message, reason)`` pairs given up since the last call, with
    ``reason`` one of ``"queue_full"``, ``"out_the_back"``, ``"no_transform"``,
    ``"empty_frame_id"``, ``"invalid_frame_id"``. ``async for message, transform in filter``
    for asyncio.
    """

    def __new__(
        cls,
        source: Union[Buffer, Client],
        target: str,
        queue_size: int = 0,
        timeout_s: Optional[float] = None,
        tolerance_ns: int = 0,
    ) -> Self: ...
    def add(self, frame_id: str, stamp_ns: _Stamp, message: object) -> None:
        """Adds ``message`` of ``frame_id`` at ``stamp_ns``."""
    def poll(self) -> list[tuple[object, StampedTransform]]:
        """The ``(message, StampedTransform)`` pairs ready now, in the order added."""
    def wait(self, timeout: float = 1.0) -> list[tuple[object, StampedTransform]]:
        """Like ``poll``, but when nothing is ready waits (GIL released) until something is or a
        message is given up, for at most ``timeout`` seconds.
        """
    def failures(self) -> list[tuple[object, _Reason]]:
        """The ``(message, reason)`` pairs given up since the last call."""
    def counters(self) -> dict[str, int]:
        """What it did so far: ``added``, ``passed`` and one count per failure reason."""
    @property
    def waiting(self) -> int:
        """How many messages wait."""
    def _take_one(self) -> Optional[tuple[object, StampedTransform]]: ...
    def _generation(self) -> Optional[int]: ...
    def _next_wait_s(self) -> float: ...
    def _wait_change(self, seen: int, timeout: float) -> int: ...
