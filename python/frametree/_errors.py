"""The exceptions frametree raises: one base class, ``frametree.Error``, and below it one class
per kind of failure, carrying the data to act on as attributes (stamps as int nanoseconds).

``LookupError`` and its subclasses mirror the Rust ``LookupError`` variants one to one, so
``except frametree.ExtrapolationError`` works as tf2 users expect. Where a builtin class means the
same thing it is a second base (``frametree.LookupError`` is a ``builtins.LookupError``, a wait that
gave up is a ``TimeoutError``), so generic handlers catch them too.

The native module builds these with the message (the Rust error's ``Display``) and the data as
keyword arguments; nothing here formats or decides anything.
"""

from __future__ import annotations

import builtins
from typing import Any, Literal, Optional


class Error(Exception):
    """Base class of every exception frametree raises."""

    def __init__(self, message: str, **data: Any) -> None:
        super().__init__(message)
        for name, value in data.items():
            setattr(self, name, value)


class LookupError(Error, builtins.LookupError):  # noqa: A001 (mirrors the Rust LookupError)
    """A lookup failed: the same errors as the Rust ``Buffer.lookup``, in process or through the
    daemon. A subclass of ``builtins.LookupError`` too."""


class InvalidFrameError(LookupError, ValueError):
    """A frame id is not valid (empty, too long, a leading '/', whitespace...)."""

    frame: str
    """The id as given."""
    reason: str
    """What is wrong with it."""


class UnknownFrameError(LookupError):
    """A frame id is valid but no transform has ever named it."""

    frame: str
    """The unknown frame."""


class NotConnectedError(LookupError):
    """Both frames exist but lie in different trees."""

    target: str
    source: str
    target_root: str
    """The root of the target's tree."""
    source_root: str
    """The root of the source's tree."""


class ExtrapolationError(LookupError):
    """A link on the path has no data at the requested time (frametree never extrapolates)."""

    child: str
    """The child frame of the link that lacks data."""
    parent: str
    """That link's parent frame."""
    kind: Literal["past", "future", "single_sample"]
    """Before the oldest sample, after the newest, or beside the only one."""
    requested_ns: int
    """The stamp the lookup needed."""
    oldest_ns: int
    """The oldest stamp the link holds."""
    newest_ns: int
    """The newest stamp the link holds."""


class LoopError(LookupError):
    """The parents recorded at the requested time form a loop."""

    frame: str
    """A frame on the loop."""
    at_ns: int
    """The stamp at which the loop exists."""


class InsertError(Error, ValueError):
    """A transform was refused; nothing was stored.

    ``kind`` says why; the other attributes are those of that kind (the rest are ``None``):
    ``invalid_frame`` (frame, reason), ``self_transform`` (frame), ``non_finite`` (parent, child),
    ``too_old`` (parent, child, stamp_ns, oldest_allowed_ns), ``loop`` (parent, child),
    ``too_many_frames`` (frame, limit: the daemon's ``--max-frames``).
    ``index`` is the position in a publisher's batch, or ``None``.
    """

    kind: Literal["invalid_frame", "self_transform", "non_finite", "too_old", "loop", "too_many_frames"]
    limit: Optional[int] = None
    frame: Optional[str] = None
    reason: Optional[str] = None
    parent: Optional[str] = None
    child: Optional[str] = None
    stamp_ns: Optional[int] = None
    oldest_allowed_ns: Optional[int] = None
    index: Optional[int] = None


class RefusedError(Error, ValueError):
    """The daemon refused by one of its own rules: another publisher owns the link, a static
    link's kind or parent would change without ``replace``, a stamp far ahead of its clock."""

    reason: str
    """The daemon's reason, in words."""


class DaemonError(Error):
    """The daemon or the shared-memory transport failed (worth retrying after a daemon restart)."""

    root: str
    """The service root."""


class DaemonUnavailableError(DaemonError, ConnectionError):
    """No daemon serves the service root."""

    lost: Optional[int] = None
    """For a publisher: earlier updates, accepted by ``send``, that the daemon died with."""


class NotPersistedError(DaemonError):
    """The daemon stored (or removed) a static link but could not write its state file: the
    change is lost when the daemon restarts."""

    child: str


class DaemonTimeoutError(DaemonError, TimeoutError):
    """The daemon did not answer in time (or a stream brought no new pose in time, or a
    publisher's ``flush`` was not acknowledged in time)."""

    after: Optional[float] = None
    """Seconds waited."""
    pending: Optional[int] = None
    """For a publisher's ``flush``: updates still unacknowledged."""


class BackpressureError(DaemonError, TimeoutError):
    """A publisher's batch was not taken by the daemon in time: it was not delivered."""

    after: float
    """Seconds waited."""


class ProtocolError(DaemonError):
    """Another protocol version, an undecodable answer, or a transport failure."""

    detail: str


class ForbiddenError(DaemonError, PermissionError):
    """This user may not do this with another user's daemon: read its mirror (not shared
    with this user's group), or make requests, inserts, streams or publish (its group, shared
    with ``serve --group`` alone, may only read; ``--group-write`` lets it do all)."""

    detail: str


class ExhaustedError(DaemonError):
    """The daemon has no room for this (too many streams or clients)."""

    what: str


class NotAvailableError(Error, TimeoutError):
    """``wait_for`` gave up: the transform did not become available within the timeout."""

    target: str
    source: str
    after: float
    """Seconds waited."""
    last: Optional[Error]
    """Why the last attempt failed (a ``LookupError`` or a ``DaemonError``)."""
