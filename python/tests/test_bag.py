"""A ROS 2 bag into a Buffer from Python: ``frametree record`` of a real daemon, then
``load_bag``; and a bad file's problems as warnings naming the file and offset."""

from __future__ import annotations

import pathlib
import signal
import subprocess
import time
import warnings

import pytest

import frametree as ft
from conftest import daemon_binary


def _record(daemon, path: pathlib.Path) -> None:
    """Records the daemon while ``frametree odometry`` drives for a second."""
    binary = str(daemon_binary())
    recorder = subprocess.Popen(
        [binary, "record", str(path), "--service", daemon.root, "--seconds", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        for _ in range(1000):
            if path.exists():
                break
            recorder.poll()
            assert recorder.returncode is None, recorder.stderr.read()
            time.sleep(0.01)
        subprocess.run(
            [binary, "odometry", "--service", daemon.root, "--seconds", "1", "--rate", "100"],
            check=True,
            capture_output=True,
        )
    finally:
        recorder.send_signal(signal.SIGINT)
        out, err = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, err


def test_a_recorded_daemon_loads_into_a_buffer_that_answers_at_any_stamp(daemon, tmp_path):
    client = ft.Client(service=daemon.root)
    client.insert_static("base_link", "laser", ft.Se2(0.5, 0.0, 0.0))
    path = tmp_path / "run.mcap"
    _record(daemon, path)

    buffer = ft.load_bag(path)
    newest = client.lookup("odom", "laser")
    assert buffer.lookup("odom", "laser").stamp_ns == newest.stamp_ns
    # Any stamp of the recording: the loaded bag answers as the daemon does.
    first = buffer.lookup("odom", "base_link", at=newest.stamp_ns - ft.secs(0.5))
    live = client.lookup("odom", "base_link", at=first.stamp_ns)
    assert abs(first.transform.x - live.transform.x) < 1e-9
    assert abs(first.transform.theta - live.transform.theta) < 1e-9


def test_problems_are_warnings_and_unreadable_files_raise(tmp_path):
    with pytest.raises(OSError):
        ft.load_bag(tmp_path / "absent.mcap")
    not_mcap = tmp_path / "notes.txt"
    not_mcap.write_text("hello")
    with pytest.raises(ValueError, match="not an MCAP file"):
        ft.load_bag(not_mcap)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(b"\x89MCAP0\r\n\x01\xff")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        buffer = ft.load_bag(cut)
    assert buffer.frames() == []
    assert any("cut.mcap is truncated at offset 8" in str(w.message) for w in caught), caught
