"""One streaming session of `hoic serve`: a bounded queue of tracked frames, a refiner, and
the refined frames sent back."""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, Protocol

from hoic.errors import SequenceError
from hoic.policy import Policy
from hoic.refine import StreamingRefiner
from hoic.refine.control import RefinedFrame
from hoic.refine.offline import refinement_method
from hoic.scene.state import HandObjectState
from hoic.stream.protocol import (
    PROTOCOL,
    FrameMessage,
    Hello,
    error_message,
    refined_message,
)
from hoic.stream.workers import RemoteRefiner

Send = Callable[[dict[str, Any]], Awaitable[None]]
"""Sends one message to the session's client."""


class SessionSink(Protocol):
    """Receives a session's refined frames as they are sent (e.g. a live viewer)."""

    def add_frame(
        self, index: int, tracked: HandObjectState | None, refined: RefinedFrame
    ) -> None: ...

    def close(self) -> None: ...


@dataclass
class SessionCounts:
    """What a session has done so far.

    Attributes:
        received: Frame messages accepted.
        dropped: Frames dropped from a full queue (drop-oldest).
        refused: Frames the refiner refused (each answered with an ``error``).
        refined: Refined frames sent.
    """

    received: int = 0
    dropped: int = 0
    refused: int = 0
    refined: int = 0


BUSY_INTERVAL = 1.0
"""Seconds between two ``busy`` messages of a session that stays overloaded."""

_END = object()
"""The queue's last item: the client said bye."""


class Session:
    """A tracker's stream, refined with its own control loop.

    Frames wait in a queue of at most `queue_size`; when a frame arrives at a full queue the
    session applies its overload policy: ``drop-oldest`` drops the oldest waiting frame (never
    the stream's first; the dropped frame is refined as a lost frame) and ``block`` stops reading
    the connection until there is room. Either way the client gets a ``busy`` message with the
    counts.

    Args:
        name: The session's id.
        hello: The client's hello.
        policy: The policy that refines it.
        refiner: Its refiner: a `StreamingRefiner` of the policy, here or in a worker process
            (`hoic.stream.workers.RemoteRefiner`).
        queue_size: Frames that may wait.
        overload: The policy where the hello names none.

    Attributes:
        sink: Gets every refined frame, or None.
    """

    def __init__(
        self,
        name: str,
        hello: Hello,
        policy: Policy,
        refiner: StreamingRefiner | RemoteRefiner,
        queue_size: int,
        overload: str,
    ) -> None:
        self.name = name
        self.hello = hello
        self.refiner = refiner
        self.policy = policy
        self.overload = hello.overload or overload
        self.queue_size = queue_size
        self.counts = SessionCounts()
        self.sink: SessionSink | None = None
        self._queue: deque[Any] = deque()  # (frame, perf_counter at arrival), then _END
        self._wake = asyncio.Event()
        self._room = asyncio.Event()
        self._room.set()
        self._started = False  # the first frame reached the refiner
        self._tracked: dict[int, HandObjectState | None] = {}
        self._busy_said = -BUSY_INTERVAL

    def welcome(self) -> dict[str, Any]:
        """The ``welcome`` message."""
        refiner = self.refiner
        return {
            "type": "welcome",
            "protocol": PROTOCOL,
            "session": self.name,
            "object": self.hello.object_name,
            "policy": self.policy.object_name,
            "fps": refiner.fps,
            "lookahead": refiner.lookahead,
            "warmup": refiner.warmup,
            "overload": self.overload,
            "queue_size": self.queue_size,
        }

    async def enqueue(self, frame: FrameMessage, send: Send) -> None:
        """Queues a frame, applying the overload policy when the queue is full."""
        if frame.index is None and frame.timestamp is None:
            # numbered by arrival, so that a dropped frame is a skipped one
            frame = FrameMessage(frame.state, self.counts.received, None, frame.valid)
        self.counts.received += 1
        if len(self._queue) >= self.queue_size:
            if self.overload == "drop-oldest":
                self._drop_oldest()
            await self._say_busy(send)
            if self.overload == "block":
                self._room.clear()
                await self._room.wait()
        self._queue.append((frame, time.perf_counter()))
        self._wake.set()

    def finish(self) -> None:
        """The client said bye: refine what waits, then the rest of the stream."""
        self._queue.append(_END)
        self._wake.set()

    def _drop_oldest(self) -> None:
        position = 0 if self._started else 1  # a stream's first frame is never dropped
        if len(self._queue) > position:
            del self._queue[position]
            self.counts.dropped += 1

    async def _say_busy(self, send: Send) -> None:
        """Tells the client the queue is full, at most once a second (with the counts)."""
        now = time.perf_counter()
        if now - self._busy_said < BUSY_INTERVAL:
            return
        self._busy_said = now
        await send(
            {
                "type": "busy",
                "queued": len(self._queue),
                "received": self.counts.received,
                "dropped": self.counts.dropped,
                "overload": self.overload,
            }
        )

    async def run(self, send: Send) -> None:
        """Refines the queued frames until the client's bye, then ends the stream."""
        while True:
            while not self._queue:
                self._wake.clear()
                await self._wake.wait()
            item = self._queue.popleft()
            if len(self._queue) < self.queue_size:
                self._room.set()
            if item is _END:
                break
            item, arrived = item
            start = time.perf_counter()
            try:
                out = await self._call(self._push, item)
            except SequenceError as error:
                self.counts.refused += 1
                await send(error_message(error))
                continue
            timing = {
                "after": self.refiner.num_frames - 1,
                "push_ms": 1e3 * (time.perf_counter() - start),
                "wait_ms": 1e3 * (start - arrived),
            }
            await self._send_all(out, send, timing)
            if not self._queue:  # idle until the next frame: compute ahead what it needs,
                # in a thread, so that the event loop sends the refined frames at once (run
                # here, it held them back: p99 latency 6.8-7.4 ms against 4.4-4.8 ms, measured)
                await asyncio.to_thread(self.refiner.prepare)
        out = await self._call(self.refiner.flush)
        await self._send_all(out, send, {"after": None, "push_ms": 0.0, "wait_ms": 0.0})
        await send(self.summary())

    async def _call(self, function: Callable[..., Any], *args: Any) -> Any:
        """Runs a call of the refiner: here, when it is in this process (a thread would only
        add its hand-over: 0.6 ms of a 2.8 ms median latency, measured), or in a thread that
        waits for the worker process that has it."""
        if isinstance(self.refiner, StreamingRefiner):
            return function(*args)
        return await asyncio.to_thread(function, *args)

    def _push(self, frame: FrameMessage) -> list[RefinedFrame]:
        out = self.refiner.push(
            frame.state, frame.index, timestamp=frame.timestamp, valid=frame.valid
        )
        self._started = True
        self._tracked[self.refiner.num_frames - 1] = frame.state if frame.valid else None
        return out

    async def _send_all(
        self, frames: list[RefinedFrame], send: Send, timing: dict[str, Any]
    ) -> None:
        """Sends refined frames with the push that completed them: ``after`` (that input
        frame's place in the stream; None at the end), ``push_ms`` (its refinement) and
        ``wait_ms`` (its time in the queue)."""
        for frame in frames:
            await send({**refined_message(frame), **timing})
            self.counts.refined += 1
            tracked = self._tracked.pop(frame.index, None)
            if self.sink is not None:
                self.sink.add_frame(frame.index, tracked, frame)

    def summary(self) -> dict[str, Any]:
        """The closing ``bye`` message: the counts and what refined the stream (as the
        offline refinement records it in ``meta["refinement"]``)."""
        counts = self.counts
        return {
            "type": "bye",
            "frames": self.refiner.num_frames,
            "received": counts.received,
            "dropped": counts.dropped,
            "refused": counts.refused,
            "refined": counts.refined,
            "resets": self.refiner.resets,
            "refinement": refinement_method(self.policy, self.refiner.as_object),
        }

    def close(self) -> None:
        """Frees the session (the client left or said bye)."""
        self._queue.clear()
        self._tracked.clear()
        self._room.set()
        if self.sink is not None:
            self.sink.close()
