"""Latency, capacity and robustness of `hoic serve`.

Starts `hoic serve` in its own process, then replays bundled test sequences from 1, 2, 4 and 8
concurrent clients in real time (each at 30 fps, as live trackers, opened 0.25 s apart), and
measures per refined frame the latency beyond the look-ahead: from sending the input frame that
completed it to receiving it. The refiner's first output waits for its smoothing window (61
frames with the shipped policies) and then comes out as a burst; that burst is reported on its own
(``warmup_ms``), not in the percentiles. A number of sessions is served in real time when no
session lost a frame to a full queue and each session's p99 stays within one frame period.

Then a bounded fuzz: one session gets random and malformed messages while another replays a
sequence; every bad message must be answered with an ``error``, the server must stay up, and
the other session's output must equal its replay without the fuzz.

Usage:
    python benchmarks/bench_stream.py [--seconds 20] [--fuzz 1000] [--json OUT]

Keys of the JSON: ``p50_ms_N``, ``p99_ms_N`` (N sessions), ``dropped_N``,
``max_realtime_sessions``, ``fuzz_messages``, ``fuzz_errors_answered``, ``fuzz_crashes``,
``fuzz_other_session_unchanged``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import msgpack
import numpy as np

from hoic.data import load_sequence
from hoic.data.bundled import bundled_sequences
from hoic.data.sequence import POSE_FIELDS, Sequence
from hoic.io_utils import write_json_atomic
from hoic.scene.state import frame_state
from hoic.stream import AsyncClient
from hoic.stream.client import replay_async

SESSIONS = (1, 2, 4, 8)
STAGGER = 0.25
"""Seconds between the openings of concurrent sessions (their first outputs come in bursts)."""


def start_server(workers: int | None) -> tuple[subprocess.Popen, str]:
    """`hoic serve` on a free port in its own process; returns it and its URL."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "hoic.cli", "serve", "--port", "0", "--max-sessions", "32"]
    if workers is not None:
        command += ["--workers", str(workers)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, text=True, env=env)
    for line in process.stdout:
        found = re.search(r"(ws://\S+)", line)
        if found:
            return process, found.group(1)
    raise RuntimeError("hoic serve exited before it listened")


async def timed_session(sequence: Sequence, url: str, delay: float = 0.0) -> dict:
    """One real-time session, opened after `delay` s; its latencies beyond the look-ahead
    (ms) and drops."""
    await asyncio.sleep(delay)
    sent = np.full(sequence.num_frames, np.nan)
    steady, burst, dropped = [], [], 0
    async with AsyncClient(url) as client:
        welcome = await client.open(sequence.object, sequence.fps, sequence.hand_scale)
        first_push = welcome["warmup"] - 1

        async def send_all() -> None:
            start = time.perf_counter()
            for t in range(sequence.num_frames):
                await asyncio.sleep(max(0.0, start + t / sequence.fps - time.perf_counter()))
                sent[t] = time.perf_counter()
                await client.send(frame_state(sequence, t), t, valid=bool(sequence.valid_mask[t]))
            await client.request({"type": "bye"})

        sender = asyncio.create_task(send_all())
        while True:
            message = await client.receive()
            if message["type"] == "refined" and message["after"] is not None:
                latency = 1e3 * (time.perf_counter() - sent[message["after"]])
                (burst if message["after"] == first_push else steady).append(latency)
            elif message["type"] == "bye":
                dropped = message["dropped"]
                break
        await sender
    return {"steady": steady, "burst": max(burst, default=0.0), "dropped": dropped}


async def concurrent(sequences: list[Sequence], url: str) -> list[dict]:
    """Sessions opened `STAGGER` s apart, as trackers that do not all start at once."""
    return await asyncio.gather(
        *(timed_session(s, url, k * STAGGER) for k, s in enumerate(sequences))
    )


def bad_messages(count: int, seed: int = 0) -> list[str | bytes]:
    """Messages that the protocol must refuse, of many kinds, each a defect by construction."""
    rng = np.random.default_rng(seed)
    good = {
        "hand_root_pos": [0.0, 0.0, 0.9],
        "hand_root_quat": [1.0, 0.0, 0.0, 0.0],
        "hand_joints": [0.1] * 20,
        "obj_pos": [0.0, 0.0, 0.8],
        "obj_quat": [1.0, 0.0, 0.0, 0.0],
    }
    junk = [None, "x", True, -1, 1e308, [], [1, "a"], {"a": 1}, [float("nan")] * 3]
    out: list[str | bytes] = []
    for k in range(count):
        kind = k % 8
        if kind == 0:  # not JSON at all
            out.append(bytes(rng.integers(0, 256, rng.integers(1, 64))).decode("latin-1"))
        elif kind == 1:  # random bytes (MessagePack of anything, or nothing)
            out.append(bytes(rng.integers(0, 256, rng.integers(1, 64))))
        elif kind == 2:  # JSON that is not a message
            out.append(json.dumps(junk[rng.integers(0, 7)]))
        elif kind == 3:  # an unknown or a misplaced type
            out.append(json.dumps({"type": ["launch", "welcome", "hello", 7][k % 4]}))
        else:  # a frame with one field broken (a frame of a stream whose first is never valid)
            frame = {"type": "frame", "valid": True, **good}
            name = POSE_FIELDS[rng.integers(0, len(POSE_FIELDS))]
            frame[name] = junk[rng.integers(0, len(junk))]
            if kind == 5:  # a good pose with an index that is not one
                frame["index"] = ["7", 1.5, True, [3]][k % 4]
                frame[name] = good[name]
            if kind == 6:
                frame["valid"] = False  # a lost first frame
                frame[name] = good[name]
            text = json.dumps(frame)
            out.append(msgpack.packb(json.loads(text)) if kind == 7 else text)
    return out


async def fuzz(url: str, sequence: Sequence, count: int) -> dict:
    """Sends `count` bad messages in one session while another replays `sequence`."""
    messages = bad_messages(count)

    async def attack() -> int:
        answered = 0
        async with AsyncClient(url) as client:  # blocking: no bad frame is dropped
            await client.open(sequence.object, sequence.fps, sequence.hand_scale, overload="block")
            for payload in messages:
                await client._live().send(payload)
            await client.request({"type": "bye"})
            while True:
                message = await client.receive()
                if message["type"] == "error":
                    answered += 1
                elif message["type"] == "bye":
                    return answered

    answered, other = await asyncio.gather(attack(), replay_async(sequence, url))
    return {"answered": answered, "other": other.refined.sequence}


def same_poses(a: Sequence, b: Sequence) -> bool:
    return all(np.array_equal(getattr(a, name), getattr(b, name)) for name in POSE_FIELDS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each session")
    parser.add_argument("--fuzz", type=int, default=1000, help="bad messages to send")
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument(
        "--workers", type=int, help="the server's refinement processes (default: one per core)"
    )
    args = parser.parse_args()

    files = [load_sequence(path) for path in bundled_sequences("box")]
    frames = round(args.seconds * files[0].fps)
    clips = [files[k % len(files)].slice_frames(0, frames) for k in range(max(SESSIONS))]
    process, url = start_server(args.workers)
    results: dict = {"seconds": args.seconds, "url": url, "workers": args.workers}
    try:
        print(
            f"{'sessions':>8}  {'p50 ms':>8}  {'p99 ms':>8}  {'max ms':>8}  {'dropped':>7}  "
            f"{'warm-up burst ms':>16}"
        )
        realtime = 0
        for n in SESSIONS:
            runs = asyncio.run(concurrent(clips[:n], url))
            steady = np.concatenate([run["steady"] for run in runs])
            worst_p99 = max(float(np.percentile(run["steady"], 99)) for run in runs)
            dropped = sum(run["dropped"] for run in runs)
            p50, p99 = float(np.percentile(steady, 50)), float(np.percentile(steady, 99))
            burst = max(run["burst"] for run in runs)
            results.update(
                {
                    f"p50_ms_{n}": p50,
                    f"p99_ms_{n}": p99,
                    f"dropped_{n}": dropped,
                    f"max_ms_{n}": float(steady.max()),
                    f"warmup_ms_{n}": burst,
                }
            )
            print(
                f"{n:>8}  {p50:>8.2f}  {p99:>8.2f}  {steady.max():>8.2f}  {dropped:>7}  "
                f"{burst:>16.1f}"
            )
            if dropped == 0 and worst_p99 <= 1e3 / files[0].fps:
                realtime = n
        results["max_realtime_sessions"] = realtime
        print(f"sessions served in real time: {realtime}")

        if args.fuzz:
            clean = asyncio.run(replay_async(clips[0].slice_frames(0, 150), url))
            outcome = asyncio.run(fuzz(url, clips[0].slice_frames(0, 150), args.fuzz))
            alive = process.poll() is None
            results.update(
                {
                    "fuzz_messages": args.fuzz,
                    "fuzz_errors_answered": outcome["answered"],
                    "fuzz_crashes": 0 if alive else 1,
                    "fuzz_other_session_unchanged": same_poses(
                        outcome["other"], clean.refined.sequence
                    ),
                }
            )
            print(
                f"fuzz: {outcome['answered']} of {args.fuzz} bad messages answered, server "
                f"{'up' if alive else 'DOWN'}, other session unchanged: "
                f"{results['fuzz_other_session_unchanged']}"
            )
    finally:
        process.terminate()
        process.wait(30)
    if args.json is not None:
        write_json_atomic(
            args.json,
            {
                k: v
                for k, v in results.items()
                if not (isinstance(v, float) and not math.isfinite(v))
            },
        )
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
