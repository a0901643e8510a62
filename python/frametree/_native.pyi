"""Type stubs of the native module ``frametree._native`` (re-exported by ``frametree``).

_Stamps are int nanoseconds (``secs(1.5) == 1_500_000_000``); ``at=None`` means the latest time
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
    """Seconds to int nanoseconds, rounded to the nearest; ``ValueError`` for NaN, inf, overflow."""

def now_ns() -> int:
    """The system clock now, int nanoseconds since the Unix epoch."""

@final
class Se2:
    """A rigid motion of the plane: rotation by ``theta``, then translation ``(x, y)``.
    ``a_from_c = a_from_b @ b_from_c``."""

    def __new__(cls, x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> Self: ...
    @staticmethod
    def identity() -> Se2: ...
    @staticmethod
    def from_cos_sin(x: float, y: float, cos: float, sin: float) -> Se2: ...
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def theta(self) -> float:
        """Radians, in (-pi, pi]."""
    @property
    def cos(self) -> float: ...
    @property
    def sin(self) -> float: ...
    def inverse(self) -> Se2:
        """``b_from_a`` for ``a_from_b``."""
    def __rmatmul__(self, other: Se2, /) -> Se2: ...
    def __matmul__(self, other: Se2, /) -> Se2:
        """Composition: ``a_from_b @ b_from_c == a_from_c``."""
    def matrix(self) -> npt.NDArray[np.float64]:
        """The 3x3 homogeneous matrix."""
    def transform_point(self, x: float, y: float) -> tuple[float, float]: ...
    def interpolate(self, other: Se2, s: float) -> Se2:
        """Translation linear, rotation along the shortest arc; s=0 self, s=1 other."""
    def approx_eq(self, other: Se2, eps: float = 1e-9) -> bool: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __ne__(self, other: object, /) -> bool: ...

@final
class StampedTransform:
    """``parent_from_child`` at ``stamp_ns``; a lookup's answer has parent=target, child=source."""

    def __new__(cls, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> Self: ...
    @property
    def parent(self) -> str: ...
    @property
    def child(self) -> str: ...
    @property
    def stamp_ns(self) -> int: ...
    @property
    def transform(self) -> Se2: ...
    def inverse(self) -> StampedTransform: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class Buffer:
    """The in-process frame tree. ``lookup(target, source)`` is ``target_from_source``."""

    def __new__(
        cls,
        cache_duration_ns: Optional[_Stamp] = None, max_samples_per_link: Optional[int] = None
    ) -> Self: ...
    @property
    def cache_duration_ns(self) -> int: ...
    def insert(self, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> None:
        """Raises ``InsertError``; a refused insert changes nothing."""
    def insert_static(self, parent: str, child: str, transform: Se2) -> None: ...
    def lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> StampedTransform:
        """Raises a ``frametree.LookupError`` subclass."""
    def lookup_between(
        self, target: str, target_at: Optional[_Stamp], source: str, source_at: Optional[_Stamp], fixed: str
    ) -> StampedTransform: ...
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
        """The velocity of ``tracking`` seen from ``observation`` over ``interval_ns`` (default
        100 ms) around ``at``, in ``reference``'s axes; raises ``ExtrapolationError`` past the
        data (``kind="short_data"`` when the data spans less than the interval)."""
    def can_lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> bool: ...
    def chain(self, target: str, source: str, at: Optional[_Stamp] = None) -> list[str]: ...
    def latest_common_time(self, target: str, source: str) -> int: ...
    def frames(self) -> list[str]: ...
    def clear(self) -> None:
        """Drops every dynamic sample; static links stay."""
    def lookup_many(
        self, target: str, source: str, stamps: _Stamps, on_error: _OnError = "raise"
    ) -> npt.NDArray[np.float64]:
        """An N×3 array of (x, y, theta), one row per stamp."""

@final
class Client:
    """The daemon's frame tree (``frametree serve``); usable from any thread."""

    def __new__(cls, service: Optional[str] = None, timeout: float = 1.0) -> Self: ...
    @property
    def service(self) -> str: ...
    @property
    def timeout(self) -> float: ...
    def hello(self) -> None: ...
    def lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> StampedTransform: ...
    def lookup_between(
        self, target: str, target_at: Optional[_Stamp], source: str, source_at: Optional[_Stamp], fixed: str
    ) -> StampedTransform: ...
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
        """The velocity of ``tracking`` seen from ``observation`` over ``interval_ns`` (default
        100 ms) around ``at``, in ``reference``'s axes; raises ``ExtrapolationError`` past the
        data (``kind="short_data"`` when the data spans less than the interval)."""
    def can_lookup(self, target: str, source: str, at: Optional[_Stamp] = None) -> bool: ...
    def chain(self, target: str, source: str, at: Optional[_Stamp] = None) -> list[str]: ...
    def latest_common_time(self, target: str, source: str) -> int: ...
    def frames(self) -> list[str]: ...
    def clear(self, dynamic_only: bool = False) -> int:
        """As tf2's ``clear()``, in the daemon: drops every link, or with ``dynamic_only`` only
        the dynamic samples (statics stay). The number of links changed."""
    def insert(self, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> None: ...
    def insert_static(self, parent: str, child: str, transform: Se2) -> None: ...
    def lookup_many(
        self, target: str, source: str, stamps: _Stamps, on_error: _OnError = "raise"
    ) -> npt.NDArray[np.float64]: ...
    def wait_for(
        self, target: str, source: str, at: Optional[_Stamp] = None, timeout: float = 1.0
    ) -> StampedTransform:
        """Blocks (GIL released) until available or ``timeout`` seconds; ``NotAvailableError``."""
    async def wait_for_async(
        self, target: str, source: str, at: Optional[_Stamp] = None, timeout: float = 1.0
    ) -> StampedTransform:
        """``wait_for`` as an awaitable that never blocks the event loop."""
    def stream(self, target: str, source: str) -> PoseStream: ...

@final
class Publisher:
    """Pushes updates to the daemon; belongs to the thread that made it."""

    def __new__(cls, service: Optional[str] = None, timeout: float = 0.5) -> Self: ...
    @property
    def id(self) -> int: ...
    @property
    def batches_sent(self) -> int: ...
    def send(self, parent: str, child: str, stamp_ns: _Stamp, transform: Se2) -> None: ...
    def send_batch(self, batch: Sequence[StampedTransform]) -> None: ...
    def send_static(self, parent: str, child: str, transform: Se2) -> None: ...
    def flush(self) -> None: ...

@final
class PoseStream:
    """Poses of ``source`` in ``target`` pushed by the daemon; belongs to its thread."""

    @property
    def target(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def skipped(self) -> int: ...
    @property
    def received(self) -> int: ...
    @property
    def sequence(self) -> int: ...
    def latest(self) -> Optional[StampedTransform]: ...
    def wait_next(self, timeout: float = 1.0) -> StampedTransform: ...
    def __iter__(self) -> Iterator[StampedTransform]: ...
    def __next__(self) -> StampedTransform: ...

def load_bag(path: Union[str, os.PathLike[str]], *, topics: Optional[Sequence[str]] = None, project: bool = False) -> Buffer:
    """A ROS 2 bag (MCAP) read into a Buffer that keeps all of it; problems are RuntimeWarnings."""
    ...

def _resolve_future(future: object, ok: bool, value: object) -> None: ...
def _rust_buffer_lookup_ns(buffer: Buffer, target: str, source: str, stamps: Sequence[int], n: int) -> float: ...
def _rust_client_lookup_ns(client: Client, target: str, source: str, at: Optional[_Stamp], n: int) -> float: ...

@final
class Velocity:
    """A velocity lookup's answer: ``vx``, ``vy`` (m/s, in ``reference``'s axes) and ``omega``
    (rad/s) of ``tracking`` seen from ``observation``, over ``[start_ns, end_ns]`` centred on
    ``stamp_ns``."""

    @property
    def vx(self) -> float: ...
    @property
    def vy(self) -> float: ...
    @property
    def omega(self) -> float: ...
    @property
    def stamp_ns(self) -> int: ...
    @property
    def start_ns(self) -> int: ...
    @property
    def end_ns(self) -> int: ...
    @property
    def tracking(self) -> str: ...
    @property
    def observation(self) -> str: ...
    @property
    def reference(self) -> str: ...

_Reason = Literal["queue_full", "out_the_back", "no_transform", "empty_frame_id", "invalid_frame_id"]

@disjoint_base
class MessageFilter:
    """The native filter; ``frametree.MessageFilter`` adds ``async for`` on top."""

    def __new__(
        cls,
        source: Union[Buffer, Client],
        target: str,
        queue_size: int = 0,
        timeout_s: Optional[float] = None,
        tolerance_ns: int = 0,
    ) -> Self: ...
    def add(self, frame_id: str, stamp_ns: _Stamp, message: object) -> None: ...
    def poll(self) -> list[tuple[object, StampedTransform]]:
        """The messages ready now with ``target <- frame_id`` at their stamp, in the order added."""
    def wait(self, timeout: float = 1.0) -> list[tuple[object, StampedTransform]]:
        """As ``poll``, waiting (GIL released) until something is ready or given up."""
    def failures(self) -> list[tuple[object, _Reason]]:
        """The messages given up since the last call, with the reason."""
    def counters(self) -> dict[str, int]: ...
    @property
    def waiting(self) -> int: ...
    def _take_one(self) -> Optional[tuple[object, StampedTransform]]: ...
    def _generation(self) -> Optional[int]: ...
    def _next_wait_s(self) -> float: ...
    def _wait_change(self, seen: int, timeout: float) -> int: ...
