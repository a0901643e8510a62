"""Fixtures: a real frametree daemon (the `frametree` binary built from this repository) on a
service root no other test or test run uses, stopped after the test.

The binary is $FRAMETREE_BIN, or target/debug/frametree (then target/release/frametree) of the
repository; when none exists the daemon tests FAIL with the reason (they never skip silently):
build it with `cargo build -p frametree-daemon`.
"""

from __future__ import annotations

import itertools
import os
import pathlib
import signal
import subprocess
import time

import pytest

import frametree as ft

REPO = pathlib.Path(__file__).resolve().parents[2]
_NEXT = itertools.count()


def daemon_binary() -> pathlib.Path:
    candidates = [os.environ.get("FRAMETREE_BIN")] if os.environ.get("FRAMETREE_BIN") else []
    candidates += [str(REPO / "target" / "debug" / "frametree"), str(REPO / "target" / "release" / "frametree")]
    for c in candidates:
        if c and os.access(c, os.X_OK):
            return pathlib.Path(c)
    pytest.fail(
        "no frametree binary: set FRAMETREE_BIN or run `cargo build -p frametree-daemon` "
        f"(looked at {candidates})"
    )


def unique_root(name: str) -> str:
    return f"ft-pytest/{name}/{os.getpid()}-{next(_NEXT)}-{time.time_ns() % 10**9}"


class Daemon:
    """A `frametree serve` child process on its own service root."""

    def __init__(self, root: str) -> None:
        self.root = root
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        env = {k: v for k, v in os.environ.items() if k != "FRAMETREE_SERVICE"}
        self.process = subprocess.Popen(
            [str(daemon_binary()), "serve", "-q", "--no-state", "--service", self.root],
            stdin=subprocess.DEVNULL,
            env=env,
        )
        client = ft.Client(service=self.root, timeout=2.0)
        deadline = time.monotonic() + 60.0  # a hang guard: far beyond a loaded machine's start-up
        while True:
            try:
                client.hello()
                return
            except ft.DaemonError:
                if self.process.poll() is not None:
                    pytest.fail(f"the daemon of {self.root} exited with {self.process.returncode}")
                if time.monotonic() > deadline:
                    self.stop()
                    pytest.fail(f"the daemon of {self.root} did not come up within 60 s")
                time.sleep(0.02)

    def stop(self) -> None:
        if self.process is None:
            return
        self.process.send_signal(signal.SIGTERM)
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self.process = None


@pytest.fixture
def root(request: pytest.FixtureRequest) -> str:
    """A service root of this test alone (no daemon)."""
    return unique_root(request.node.name)


@pytest.fixture
def daemon(root: str):
    d = Daemon(root)
    d.start()
    yield d
    d.stop()


@pytest.fixture
def client(daemon: Daemon) -> ft.Client:
    # Generous: a loaded 2-core CI machine.
    return ft.Client(service=daemon.root, timeout=5.0)
