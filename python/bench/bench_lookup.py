"""Python lookups: frametree against pytransform3d's TemporalTransformManager (pure Python)
and schiebung (Rust with Python bindings), on the same depth-5 tree, and frametree's Python
lookup against its own Rust lookup, all in the same run.

The tree is the one of the Rust benchmark `benches/buffer.rs`: a chain frame_0 -> ... ->
frame_5 of dynamic links, 300 samples 10 ms apart each; every query asks for the pose of
frame_5 in frame_0 at a stamp 5 ms after a stored one (so every link interpolates), cycling
through 1024 stamps spread over the history. Every library's answers are checked against
frametree's before anything is timed.

The Rust figure is a timing loop in the native module (`frametree._native._rust_buffer_lookup_ns`):
the same `Buffer::lookup` on the same buffer and stamps, in the same process, without Python
in the loop. With `--daemon PATH` (a `frametree` binary) the script also times `Client.lookup`
against the Rust client's lookup through a daemon it starts.

Run (after `pip install ./python pytransform3d schiebung`):
    python python/bench/bench_lookup.py [--daemon target/release/frametree] [--json out.json]
A library that is not installed is reported as such and left out; the rest is measured.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import frametree as ft
from frametree import _native

DEPTH = 5
SAMPLES = 300
STEP_NS = 10_000_000
QUERIES = 1024
ROUNDS = 7


def link_pose(link: int, i: int) -> tuple[float, float, float]:
    """The pose of frame_{link} in frame_{link-1} at sample i: moving and turning."""
    return (0.1 * link + 0.001 * i, 0.05 * math.sin(0.01 * i + link), 0.2 * math.sin(0.003 * i + 0.5 * link))


def query_stamps() -> list[int]:
    rng = np.random.default_rng(5)
    idx = rng.integers(1, SAMPLES - 2, QUERIES)
    return [int(i) * STEP_NS + STEP_NS // 2 for i in idx]


def frame(i: int) -> str:
    return f"frame_{i}"


def build_frametree() -> ft.Buffer:
    b = ft.Buffer(cache_duration_ns=ft.secs(10.0))
    for link in range(1, DEPTH + 1):
        for i in range(SAMPLES):
            b.insert(frame(link - 1), frame(link), i * STEP_NS, ft.Se2(*link_pose(link, i)))
    return b


def timed(fn, n: int) -> float:
    """Median over ROUNDS of the mean ns per call of `fn(n)` (which runs n lookups)."""
    per_call = []
    for _ in range(ROUNDS):
        start = time.perf_counter_ns()
        fn(n)
        per_call.append((time.perf_counter_ns() - start) / n)
    return statistics.median(per_call)


def bench_frametree(b: ft.Buffer, stamps: list[int]) -> dict[str, float]:
    lookup, root, leaf = b.lookup, frame(0), frame(DEPTH)
    cycle = (stamps * (1 + 200_000 // len(stamps)))

    def python_loop(n: int) -> None:
        for t in cycle[:n]:
            lookup(root, leaf, t)

    def empty_loop(n: int) -> None:
        for t in cycle[:n]:
            pass

    arr = np.array(stamps, dtype=np.int64)
    many = b.lookup_many
    return {
        "python": timed(python_loop, 100_000),
        "python_loop_overhead": timed(empty_loop, 100_000),
        "rust": statistics.median(_native._rust_buffer_lookup_ns(b, root, leaf, stamps, 400_000) for _ in range(ROUNDS)),
        "lookup_many_per_stamp": timed(lambda n: [many(root, leaf, arr) for _ in range(n // len(stamps))], 100 * len(stamps)),
    }


def bench_pytransform3d(b: ft.Buffer, stamps: list[int]) -> float | str:
    try:
        from pytransform3d.transform_manager import NumpyTimeseriesTransform, TemporalTransformManager
    except ImportError as e:
        return f"not installed ({e})"
    tm = TemporalTransformManager()
    times = np.arange(SAMPLES) * (STEP_NS * 1e-9)
    for link in range(1, DEPTH + 1):
        pqs = np.zeros((SAMPLES, 7))
        for i in range(SAMPLES):
            x, y, th = link_pose(link, i)
            pqs[i] = [x, y, 0.0, math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)]
        # add_transform(A, B, A2B): maps frame_{link} coordinates into frame_{link-1}.
        tm.add_transform(frame(link), frame(link - 1), NumpyTimeseriesTransform(times, pqs))
    leaf, root = frame(DEPTH), frame(0)

    def pose(t_ns: int) -> tuple[float, float, float]:
        m = tm.get_transform_at_time(leaf, root, t_ns * 1e-9)
        return m[0, 3], m[1, 3], math.atan2(m[1, 0], m[0, 0])

    # Same answers: exact at stored stamps; ScLERP vs frametree's linear interpolation differ
    # slightly between them.
    for t in stamps[::61]:
        stored = t - STEP_NS // 2
        want = b.lookup(root, leaf, stored).transform
        got = pose(stored)
        assert np.allclose(got, (want.x, want.y, want.theta), atol=1e-9), (got, want)
        mid = b.lookup(root, leaf, t).transform
        assert np.allclose(pose(t), (mid.x, mid.y, mid.theta), atol=1e-4)
    seconds = [t * 1e-9 for t in stamps]
    get = tm.get_transform_at_time

    def loop(n: int) -> None:
        for i in range(n):
            get(leaf, root, seconds[i % QUERIES])

    return timed(loop, 300)


def bench_schiebung(b: ft.Buffer, stamps: list[int]) -> float | str:
    try:
        import schiebung
    except ImportError as e:
        return f"cannot be imported here ({e})"
    tree = schiebung.BufferTree()
    dynamic = schiebung.TransformType.dynamic_transform()
    for link in range(1, DEPTH + 1):
        for i in range(SAMPLES):
            x, y, th = link_pose(link, i)
            # update(parent, child, ...): lookup_transform(parent, child) is the child's pose in the parent.
            iso = schiebung.StampedIsometry([x, y, 0.0], [0.0, 0.0, math.sin(th / 2), math.cos(th / 2)], i * STEP_NS)
            tree.update(frame(link - 1), frame(link), iso, dynamic)
    root, leaf = frame(0), frame(DEPTH)

    def pose(t_ns: int) -> tuple[float, float, float]:
        r = tree.lookup_transform(root, leaf, t_ns)
        (x, y, _), (_, _, yaw) = r.translation(), r.euler_angles()
        return x, y, yaw

    for t in stamps[::61]:
        for at in (t - STEP_NS // 2, t):
            want = b.lookup(root, leaf, at).transform
            assert np.allclose(pose(at), (want.x, want.y, want.theta), atol=1e-6), (pose(at), want)
    get = tree.lookup_transform

    def loop(n: int) -> None:
        for i in range(n):
            get(root, leaf, stamps[i % QUERIES])

    return timed(loop, 50_000)


def bench_client(binary: str, stamps: list[int]) -> dict[str, float]:
    root_name = f"ft-bench-py/{os.getpid()}"
    daemon = subprocess.Popen([binary, "serve", "-q", "--no-state", "--service", root_name], stdin=subprocess.DEVNULL)
    try:
        c = ft.Client(service=root_name, timeout=5.0)
        deadline = time.monotonic() + 20
        while True:
            try:
                c.hello()
                break
            except ft.DaemonError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.02)
        p = ft.Publisher(service=root_name)
        for i in range(SAMPLES):
            p.send_batch([ft.StampedTransform(frame(l - 1), frame(l), i * STEP_NS, ft.Se2(*link_pose(l, i))) for l in range(1, DEPTH + 1)])
        p.flush()
        root, leaf = frame(0), frame(DEPTH)
        lookup = c.lookup

        def loop(n: int) -> None:
            for i in range(n):
                lookup(root, leaf, stamps[i % QUERIES])

        return {
            "python": timed(loop, 5_000),
            "rust": statistics.median(_native._rust_client_lookup_ns(c, root, leaf, stamps[0], 5_000) for _ in range(ROUNDS)),
        }
    finally:
        daemon.terminate()
        daemon.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--daemon", help="a frametree binary: also time Client.lookup through it")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()

    stamps = query_stamps()
    b = build_frametree()
    results: dict[str, object] = {"python": sys.version.split()[0], "frametree": bench_frametree(b, stamps)}
    results["pytransform3d"] = bench_pytransform3d(b, stamps)
    results["schiebung"] = bench_schiebung(b, stamps)
    if args.daemon:
        results["client"] = bench_client(args.daemon, stamps)

    f = results["frametree"]
    print(f"depth-{DEPTH} lookup, interpolated, median of {ROUNDS} rounds (ns per lookup, Python {results['python']})")
    print(f"  frametree Buffer.lookup (Python)  {f['python']:10.0f}   (of which the bare for loop: {f['python_loop_overhead']:.0f})")
    print(f"  frametree Buffer::lookup (Rust)   {f['rust']:10.0f}   Python/Rust = {f['python'] / f['rust']:.2f}x (goal <= 3x)")
    print(f"  frametree lookup_many, per stamp  {f['lookup_many_per_stamp']:10.0f}")
    for name, goal in [("pytransform3d", ">= 20x"), ("schiebung", "> 1x")]:
        r = results[name]
        if isinstance(r, float):
            print(f"  {name:32s}  {r:10.0f}   frametree is {r / f['python']:.1f}x faster (goal {goal})")
        else:
            print(f"  {name:32s}  not measured: {r}")
    if "client" in results:
        c = results["client"]
        print(f"  frametree Client.lookup (Python)  {c['python']:10.0f}")
        print(f"  frametree Client::lookup (Rust)   {c['rust']:10.0f}   Python/Rust = {c['python'] / c['rust']:.2f}x")
    if args.json:
        with open(args.json, "w") as out:
            json.dump(results, out, indent=2)


if __name__ == "__main__":
    main()
