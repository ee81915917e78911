"""The streaming server and its clients: replays equal the offline refinement, bad messages are
answered without harming any session, overload is handled as documented."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import msgpack
import numpy as np
import pytest
from websockets.sync.client import connect

from hoic.cli import main
from hoic.data import load_sequence, save_sequence
from hoic.data.bundled import bundled_sequences
from hoic.data.sequence import POSE_FIELDS, Sequence
from hoic.errors import ConfigError
from hoic.policy import Policy
from hoic.policy.bundled_policies import bundled_policy_path
from hoic.refine import refine_sequence
from hoic.scene.state import frame_state
from hoic.stream import AsyncClient, Client, ServeConfig, StreamServer, replay
from hoic.stream.protocol import frame_message


@pytest.fixture(scope="module")
def policy() -> Policy:
    return Policy.load(bundled_policy_path("box"))


@pytest.fixture(scope="module")
def clip() -> Sequence:
    """130 frames of a bundled test sequence, with a lost frame in it."""
    clip = load_sequence(bundled_sequences("box")[0]).slice_frames(0, 130)
    valid = clip.valid_mask.copy()
    valid[70] = False
    return dataclasses.replace(clip, valid=valid)


@pytest.fixture(scope="module")
def offline(policy: Policy, clip: Sequence) -> Sequence:
    return refine_sequence(policy, clip).sequence


@pytest.fixture(scope="module")
def server(policy: Policy) -> Iterator[StreamServer]:
    """A server whose sessions are refined in one worker process."""
    config = ServeConfig(port=0, queue_size=8, workers=1)
    with StreamServer([policy], config).start() as running:
        yield running


def _assert_same(refined: Sequence, offline: Sequence) -> None:
    for name in POSE_FIELDS:
        np.testing.assert_array_equal(getattr(refined, name), getattr(offline, name), name)
    assert refined.extras.keys() == offline.extras.keys()
    for name, values in offline.extras.items():
        np.testing.assert_array_equal(refined.extras[name], values, name)
    assert refined.meta["refinement"] == json.loads(json.dumps(offline.meta["refinement"]))


@pytest.mark.parametrize("binary", [False, True], ids=["json", "msgpack"])
def test_a_replay_equals_the_offline_refinement(
    server: StreamServer, clip: Sequence, offline: Sequence, binary: bool
) -> None:
    result = replay(clip, server.url, binary=binary)
    assert result.dropped == 0 and result.errors == []
    _assert_same(result.refined.sequence, offline)
    assert not server.sessions  # the session was freed after its bye


def test_sessions_refined_in_the_servers_own_process_equal_it_too(
    policy: Policy, clip: Sequence, offline: Sequence
) -> None:
    with StreamServer([policy], ServeConfig(port=0, workers=0)).start() as server:
        _assert_same(replay(clip, server.url, binary=True).refined.sequence, offline)


def test_two_sessions_at_once_each_equal_their_own_refinement(
    server: StreamServer, clip: Sequence, offline: Sequence
) -> None:
    other = clip.slice_frames(20, 130)

    async def both() -> list:
        from hoic.stream.client import replay_async

        return await asyncio.gather(
            replay_async(clip, server.url), replay_async(other, server.url, binary=True)
        )

    first, second = asyncio.run(both())
    _assert_same(first.refined.sequence, offline)
    alone = replay(other, server.url)
    _assert_same(second.refined.sequence, alone.refined.sequence)


def test_bad_messages_are_answered_and_the_session_goes_on(
    server: StreamServer, clip: Sequence, offline: Sequence
) -> None:
    with Client(server.url) as client:
        client.request({"type": "frame", "index": 0})  # before the hello
        assert client.receive(10)["field"] == "type"
        client.request({"type": "hello", "object": "mug", "fps": 30})
        reply = client.receive(10)
        assert reply["type"] == "error" and reply["field"] == "object"
        assert "box" in reply["fix"]
        client.request({"type": "hello", "object": "box", "fps": 25.0})
        assert client.receive(10)["field"] == "fps"
        welcome = client.open("box", clip.fps, clip.hand_scale, overload="block")
        assert welcome["lookahead"] == 45 and welcome["warmup"] == 61
        bad = [
            "not json",
            json.dumps([1, 2]),
            json.dumps({"type": "launch"}),
            json.dumps({"type": "frame", "index": "seven"}),
            json.dumps({"type": "frame", "hand_root_pos": [0, 0, 0]}),
        ]
        fields, early = [], []
        for t in range(clip.num_frames):
            if t == 40:
                for payload in bad:
                    client._connection.send(payload)
                    reply = client.receive(10)
                    while reply["type"] != "error":  # a busy message may come first
                        early.append(reply)
                        reply = client.receive(10)
                    fields.append(reply["field"])
                state = frame_state(clip, t)
                broken = frame_message(state, t, valid=True)
                broken["hand_root_quat"] = [0.0, 0.0, 0.0, 0.0]  # refused by the refiner
                client.request(broken)
            client.send(frame_state(clip, t), t, valid=bool(clip.valid_mask[t]))
        messages, summary = client.close_session()
    messages = early + messages
    assert fields == ["message", "message", "type", "index", "hand_root_quat"]
    errors = [m for m in messages if m["type"] == "error"]
    assert [e["field"] for e in errors] == ["hand_root_quat"] and summary["refused"] == 1
    refined = [m for m in messages if m["type"] == "refined"]
    assert [m["index"] for m in refined] == list(range(clip.num_frames))
    poses = np.array([m["obj_pos"] for m in refined])
    np.testing.assert_array_equal(poses, offline.obj_pos)  # the refused frame changed nothing


def test_a_full_queue_drops_the_oldest_frames_and_says_so(
    server: StreamServer, clip: Sequence
) -> None:
    """Frames sent all at once to a queue of 8: the oldest waiting ones are dropped (never the
    first), a busy message counts them, and every frame still comes out, dropped ones bridged."""
    with Client(server.url) as client:
        client.open("box", clip.fps, clip.hand_scale, overload="drop-oldest")
        for t in range(clip.num_frames):
            client.send(frame_state(clip, t), t)
        messages, summary = client.close_session()
    busy = [m for m in messages if m["type"] == "busy"]
    refined = [m for m in messages if m["type"] == "refined"]
    assert summary["dropped"] > 0 and busy and busy[0]["overload"] == "drop-oldest"
    assert [m["index"] for m in refined] == list(range(clip.num_frames))
    assert refined[0]["bridged"] == 0
    assert sum(m["bridged"] != 0 for m in refined) >= summary["dropped"]


def test_a_client_that_leaves_mid_stream_frees_its_session(
    server: StreamServer, clip: Sequence
) -> None:
    with Client(server.url) as client:
        client.open("box", clip.fps, clip.hand_scale)
        for t in range(30):
            client.send(frame_state(clip, t), t)
        assert len(server.sessions) == 1
    for _ in range(200):
        if not server.sessions:
            break
        asyncio.run(asyncio.sleep(0.01))
    assert not server.sessions


def test_the_async_client_speaks_msgpack(server: StreamServer, clip: Sequence) -> None:
    async def exchange() -> tuple[dict, dict]:
        async with AsyncClient(server.url, binary=True) as client:
            welcome = await client.open("box", clip.fps, clip.hand_scale)
            await client._live().send(msgpack.packb({"type": "frame", "valid": "yes"}))
            return welcome, await client.receive()

    welcome, reply = asyncio.run(exchange())
    assert welcome["session"].startswith("s") and reply["field"] == "valid"
    with connect(server.url) as raw:  # and JSON, answered in JSON
        raw.send(json.dumps({"type": "bye"}))
        assert json.loads(raw.recv(10))["type"] == "error"


def test_listening_beyond_loopback_needs_a_flag() -> None:
    with pytest.raises(ConfigError, match="allow_remote"):
        ServeConfig(host="0.0.0.0")
    assert ServeConfig(host="0.0.0.0", allow_remote=True).host == "0.0.0.0"
    with pytest.raises(ConfigError, match="overload"):
        ServeConfig(overload="grow")


def test_the_replay_command_writes_what_hoic_refine_writes(
    server: StreamServer, clip: Sequence, tmp_path: Path
) -> None:
    source = save_sequence(clip, tmp_path / "clip.npz")
    out, numbers = tmp_path / "refined.npz", tmp_path / "replay.json"
    argv = ["stream", "replay", str(source), "--url", server.url, "--out", str(out)]
    assert main([*argv, "--json", str(numbers)]) == 0
    assert (
        main(
            ["refine", "--policy", "box", "--input", str(source), "--out", str(tmp_path / "o.npz")]
        )
        == 0
    )
    _assert_same(load_sequence(out), load_sequence(tmp_path / "o.npz"))
    assert json.loads(numbers.read_text())["dropped"] == 0


def test_hoic_serve_answers_and_stops_on_sigterm() -> None:
    command = [sys.executable, "-m", "hoic.cli", "serve", "--port", "0", "--policy", "box"]
    with subprocess.Popen([*command, "--workers", "1"], stdout=subprocess.PIPE, text=True) as serve:
        try:
            assert serve.stdout.readline().startswith("loading box")
            line = serve.stdout.readline()
            url = re.search(r"(ws://\S+)", line).group(1)
            with Client(url) as client:
                welcome = client.open("box", 30.0)
                _, summary = client.close_session()
            assert welcome["policy"] == "box" and summary["frames"] == 0
        finally:
            serve.send_signal(signal.SIGTERM)
            try:
                out, _ = serve.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                serve.kill()  # a server that ignores SIGTERM fails the test instead of hanging it
                raise
    assert serve.returncode == 0 and "stopped" in out
