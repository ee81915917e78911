"""Clients of `hoic serve`: a blocking one, an asyncio one, and the replay of a sequence file."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from websockets.asyncio.client import ClientConnection
from websockets.asyncio.client import connect as connect_async
from websockets.sync.client import ClientConnection as SyncConnection
from websockets.sync.client import connect as connect_sync

from hoic.data.sequence import Sequence
from hoic.errors import HoicError
from hoic.refine.control import RefinedFrame
from hoic.refine.offline import RefinedSequence, assemble_output
from hoic.scene.state import HandObjectState, frame_state
from hoic.stream.protocol import PROTOCOL, decode, encode, frame_message, parse_refined


class StreamError(HoicError):
    """The server refused the session or a message (its ``error`` message is `reply`)."""

    def __init__(self, reply: dict[str, Any]) -> None:
        self.reply = reply
        super().__init__(str(reply.get("message", reply)))


def hello_message(
    object_name: str,
    fps: float,
    hand_scale: float = 1.0,
    *,
    overload: str | None = None,
    as_object: str | None = None,
    camera: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``hello`` that opens a session (see `hoic.stream.protocol.Hello`)."""
    message: dict[str, Any] = {
        "type": "hello",
        "protocol": PROTOCOL,
        "object": object_name,
        "fps": float(fps),
        "hand_scale": float(hand_scale),
    }
    for key, value in (("overload", overload), ("as_object", as_object), ("camera", camera)):
        if value is not None:
            message[key] = value
    return message


def _welcomed(reply: dict[str, Any]) -> dict[str, Any]:
    if reply.get("type") != "welcome":
        raise StreamError(reply)
    return reply


class Client:
    """A blocking client: open a session, send frames, read what comes back.

    Example::

        with Client("ws://127.0.0.1:8765") as client:
            welcome = client.open("box", fps=30.0, hand_scale=1.0)
            for t, state in enumerate(states):
                client.send(state, index=t)
                for message in client.poll():
                    ...  # "refined", "busy" or "error" messages
            refined, summary = client.close_session()

    Args:
        url: The server's address (``ws://host:port``).
        binary: Speak MessagePack instead of JSON.
    """

    def __init__(self, url: str, binary: bool = False) -> None:
        self.binary = binary
        self._connection: SyncConnection = connect_sync(url, compression=None)

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self._connection.close()

    def request(self, message: dict[str, Any]) -> None:
        """Sends any message."""
        self._connection.send(encode(message, self.binary))

    def receive(self, timeout: float | None = None) -> dict[str, Any]:
        """The next message from the server (waits at most `timeout` s; TimeoutError after)."""
        return decode(self._connection.recv(timeout))

    def open(self, object_name: str, fps: float, hand_scale: float = 1.0, **hello: Any) -> dict:
        """Opens the session; returns the ``welcome`` (with its ``lookahead``).

        Raises:
            StreamError: The server refused the hello.
        """
        self.request(hello_message(object_name, fps, hand_scale, **hello))
        return _welcomed(self.receive())

    def send(
        self,
        state: HandObjectState | None,
        index: int | None = None,
        *,
        timestamp: float | None = None,
        valid: bool = True,
    ) -> None:
        """Sends one tracked frame."""
        self.request(frame_message(state, index, timestamp, valid))

    def poll(self) -> list[dict[str, Any]]:
        """The messages that have arrived, without waiting."""
        out = []
        while True:
            try:
                out.append(self.receive(timeout=0))
            except TimeoutError:
                return out

    def close_session(self, timeout: float = 60.0) -> tuple[list[dict[str, Any]], dict[str, Any]]:
        """Says bye; returns the messages until the server's ``bye`` and that ``bye``."""
        self.request({"type": "bye"})
        messages = []
        while True:
            message = self.receive(timeout)
            if message["type"] == "bye":
                return messages, message
            messages.append(message)


class AsyncClient:
    """The asyncio client; the same calls as `Client`, awaited.

    Args:
        url: The server's address.
        binary: Speak MessagePack instead of JSON.
    """

    def __init__(self, url: str, binary: bool = False) -> None:
        self.url = url
        self.binary = binary
        self._connection: ClientConnection | None = None

    async def __aenter__(self) -> AsyncClient:
        self._connection = await connect_async(self.url, compression=None)
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._live().close()

    def _live(self) -> ClientConnection:
        if self._connection is None:
            raise RuntimeError("use the client in `async with AsyncClient(url) as client`")
        return self._connection

    async def request(self, message: dict[str, Any]) -> None:
        """Sends any message."""
        await self._live().send(encode(message, self.binary))

    async def receive(self) -> dict[str, Any]:
        """The next message from the server."""
        return decode(await self._live().recv())

    async def open(
        self, object_name: str, fps: float, hand_scale: float = 1.0, **hello: Any
    ) -> dict[str, Any]:
        """Opens the session; returns the ``welcome``.

        Raises:
            StreamError: The server refused the hello.
        """
        await self.request(hello_message(object_name, fps, hand_scale, **hello))
        return _welcomed(await self.receive())

    async def send(
        self,
        state: HandObjectState | None,
        index: int | None = None,
        *,
        timestamp: float | None = None,
        valid: bool = True,
    ) -> None:
        """Sends one tracked frame."""
        await self.request(frame_message(state, index, timestamp, valid))


@dataclass
class Replay:
    """What a replay got back.

    Attributes:
        refined: The refined sequence, as `hoic refine` writes it.
        added_ms: Per refined frame completed by a push, the time from sending the input frame
            that completed it to receiving it (ms): the latency beyond the look-ahead.
        dropped: Frames the server dropped from a full queue.
        errors: The server's ``error`` messages.
        busy: How many ``busy`` messages came.
    """

    refined: RefinedSequence
    added_ms: NDArray[np.float64]
    dropped: int
    errors: list[dict[str, Any]] = field(default_factory=list)
    busy: int = 0


async def replay_async(
    sequence: Sequence,
    url: str,
    *,
    realtime: bool = False,
    binary: bool = False,
    overload: str | None = None,
) -> Replay:
    """Streams a sequence's frames to a server and assembles the refined frames.

    Args:
        sequence: The kinematic input (its lost frames are sent as lost).
        url: The server.
        realtime: Send at the sequence's rate, as a live tracker; otherwise as fast as the
            server takes them.
        binary: MessagePack instead of JSON.
        overload: The session's overload policy; by default ``block`` when not in real time
            (nothing dropped: the output equals `hoic refine`'s) and the server's in real time.

    Raises:
        StreamError: The server refused the session.
    """
    if overload is None and not realtime:
        overload = "block"
    valid = sequence.valid if sequence.valid is not None else np.ones(sequence.num_frames, bool)
    sent = np.full(sequence.num_frames, np.nan)
    async with AsyncClient(url, binary) as client:
        await client.open(sequence.object, sequence.fps, sequence.hand_scale, overload=overload)

        async def send_all() -> None:
            start = time.perf_counter()
            for t in range(sequence.num_frames):
                if realtime:
                    await asyncio.sleep(max(0.0, start + t / sequence.fps - time.perf_counter()))
                sent[t] = time.perf_counter()
                await client.send(frame_state(sequence, t), t, valid=bool(valid[t]))
            await client.request({"type": "bye"})

        sender = asyncio.create_task(send_all())
        frames: list[RefinedFrame] = []
        added, errors, busy = [], [], 0
        while True:
            message = await client.receive()
            kind = message["type"]
            if kind == "refined":
                frames.append(parse_refined(message))
                if message.get("after") is not None:
                    added.append(1e3 * (time.perf_counter() - sent[message["after"]]))
            elif kind == "busy":
                busy += 1
            elif kind == "error":
                errors.append(message)
                if message.get("fatal"):
                    raise StreamError(message)
            elif kind == "bye":
                summary = message
                break
        await sender
    refined = assemble_output(frames, sequence, summary["refinement"])
    return Replay(refined, np.array(added), int(summary["dropped"]), errors, busy)


def replay(sequence: Sequence, url: str, **options: Any) -> Replay:
    """`replay_async` run to its end (see there)."""
    return asyncio.run(replay_async(sequence, url, **options))
