"""`hoic serve`: a WebSocket server that refines the streams of live trackers.

Each connection is one session (`hoic.stream.session.Session`): its own control loop, its own
bounded queue. The sessions share the event loop; their refinement steps run in threads, so a
slow session never stalls another's network traffic.
"""

from __future__ import annotations

import asyncio
import ipaddress
import logging
import os
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed

from hoic.errors import ConfigError, HoicError
from hoic.policy import Policy
from hoic.refine import StreamingRefiner
from hoic.stream.protocol import (
    OVERLOAD_POLICIES,
    Hello,
    ProtocolError,
    decode,
    encode,
    error_message,
    parse_frame,
    parse_hello,
)
from hoic.stream.session import Send, Session, SessionSink
from hoic.stream.workers import RemoteRefiner, WorkerPool, warm_up

log = logging.getLogger(__name__)

SinkFactory = Callable[[str, Hello], SessionSink | None]
"""Makes the sink of a new session from its id and hello (e.g. a live viewer's scene)."""


@dataclass(frozen=True)
class ServeConfig:
    """How `hoic serve` listens and queues.

    Attributes:
        host: The interface to listen on; loopback by default. Another address serves every
            machine that can reach it and needs ``allow_remote``.
        port: TCP port (0: any free one).
        allow_remote: Listen on a non-loopback address.
        queue_size: Frames a session may have waiting (90: 3 s at 30 Hz).
        overload: The default overload policy (`hoic.stream.protocol.OVERLOAD_POLICIES`); a
            session's hello may choose its own.
        max_sessions: Sessions at once; one more is refused with an ``error``.
        max_message_bytes: The largest message accepted (a frame is about 1 kB).
        workers: Worker processes that refine sessions beside the server's own process
            (`hoic.stream.workers`); None: one per core beyond the first. A new session goes
            where the fewest are: the server's own process first (its refinement runs in a
            thread there, without the hop to another process: the lowest latency), then the
            workers. 0: every session in the server's process (whose threads share one core).
    """

    host: str = "127.0.0.1"
    port: int = 8765
    allow_remote: bool = False
    queue_size: int = 90
    overload: str = "drop-oldest"
    max_sessions: int = 16
    max_message_bytes: int = 1 << 16
    workers: int | None = None

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 0:
            raise ConfigError(f"workers = {self.workers}; use a count >= 0 (0: no processes)")
        if self.overload not in OVERLOAD_POLICIES:
            raise ConfigError(f"overload = {self.overload!r}; use one of {OVERLOAD_POLICIES}")
        for name in ("queue_size", "max_sessions", "max_message_bytes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} = {getattr(self, name)}; use a count >= 1")
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"port = {self.port}; use 0..65535")
        if not self.allow_remote and not _is_loopback(self.host):
            raise ConfigError(
                f"host = {self.host!r} is not a loopback address: every machine that reaches "
                "it could stream to the server; pass allow_remote=True (--allow-remote) to "
                "listen there"
            )


class StreamServer:
    """Serves `hoic.stream/1` sessions with a set of policies (one per object).

    Use it in an event loop (``await server.serve_forever()``), or in a background thread
    (``with StreamServer(...).start() as server: ... server.url``).

    Args:
        policies: The policies; a session's object picks its policy (``as_object`` picks
            another object's).
        config: Host, port, queues.
        sinks: Makes a sink for each new session (a live viewer), or None.

    Raises:
        ConfigError: No policy, or two for one object.
    """

    def __init__(
        self,
        policies: Iterable[Policy],
        config: ServeConfig | None = None,
        sinks: SinkFactory | None = None,
    ) -> None:
        self.config = config or ServeConfig()
        self.policies: dict[str, Policy] = {}
        for policy in policies:
            if policy.object_name in self.policies:
                raise ConfigError(
                    f"two policies for {policy.object_name!r}; serve one policy per object"
                )
            self.policies[policy.object_name] = policy
        if not self.policies:
            raise ConfigError("no policy to serve; give at least one (--policy NAME|PATH)")
        self._sinks = sinks
        self.sessions: dict[str, Session] = {}
        self._count = 0
        self._server: Server | None = None
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._pool: WorkerPool | None = None
        self._loaded = False
        self.port = self.config.port

    @property
    def url(self) -> str:
        """The server's address, e.g. ``ws://127.0.0.1:8765``."""
        host = self.config.host
        return f"ws://{f'[{host}]' if ':' in host else host}:{self.port}"

    def load(self) -> None:
        """Starts the worker processes (each loads the policies and their compiled kernels)
        and loads the kernels here too, so that the first session does not wait for them.
        `serve_forever` calls it when it was not called before."""
        if self._loaded:
            return
        count = self.config.workers
        count = max(0, (os.cpu_count() or 1) - 1) if count is None else count
        if count:
            self._pool = WorkerPool(self.policies, count)
        for policy in self.policies.values():
            warm_up(policy)
        self._loaded = True

    async def serve_forever(self, listening: Callable[[], None] | None = None) -> None:
        """Listens until `stop` (or the task is cancelled); calls `listening` once it
        listens."""
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        await asyncio.to_thread(self.load)
        try:
            await self._listen(listening)
        finally:
            if self._pool is not None:
                self._pool.stop()
                self._pool, self._loaded = None, False

    async def _listen(self, listening: Callable[[], None] | None) -> None:
        config = self.config
        async with serve(
            self._handle,
            config.host,
            config.port,
            max_size=config.max_message_bytes,
            compression=None,  # frames are small; deflate would only add latency
        ) as server:
            self._server = server
            self.port = next(iter(server.sockets)).getsockname()[1]
            if listening is not None:
                listening()
            await self._stop.wait()

    def start(self) -> StreamServer:
        """Serves in a background thread; returns once listening."""
        ready = threading.Event()
        failure: list[BaseException] = []

        def run() -> None:
            try:
                asyncio.run(self.serve_forever(ready.set))
            except BaseException as error:  # reported to the starting thread
                failure.append(error)
                ready.set()

        self._thread = threading.Thread(target=run, name="hoic-serve", daemon=True)
        self._thread.start()
        ready.wait()
        if failure:
            raise failure[0]
        return self

    def stop(self) -> None:
        """Stops listening and closes every session."""
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def __enter__(self) -> StreamServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    async def _handle(self, connection: ServerConnection) -> None:
        """One connection: a hello, frames, a bye; errors answered, the session going on."""
        session: Session | None = None
        worker: asyncio.Task[None] | None = None
        binary = False

        async def send(message: dict[str, Any]) -> None:
            await connection.send(encode(message, binary))

        try:
            async for payload in connection:
                if session is None:
                    binary = isinstance(payload, bytes)
                try:
                    message = decode(payload)
                    kind = message["type"]
                    if session is None:
                        if kind != "hello":
                            raise ProtocolError(
                                "type",
                                kind,
                                "comes before the session's hello",
                                "send a hello first",
                            )
                        session = await self._open(parse_hello(message, binary))
                        await send(session.welcome())
                        worker = asyncio.create_task(_work(session, send, connection))
                    elif kind == "frame":
                        await session.enqueue(parse_frame(message), send)
                    elif kind == "bye":
                        session.finish()
                        await worker
                        return
                    else:
                        raise ProtocolError(
                            "type", kind, "is not expected in an open session", "send frame or bye"
                        )
                except HoicError as error:
                    await send(error_message(error))
        except ConnectionClosed:
            pass
        finally:
            if worker is not None and not worker.done():
                worker.cancel()
            if session is not None:
                session.close()
                self.sessions.pop(session.name, None)
                if isinstance(session.refiner, RemoteRefiner):
                    await asyncio.to_thread(session.refiner.close)

    async def _open(self, hello: Hello) -> Session:
        if len(self.sessions) >= self.config.max_sessions:
            raise ProtocolError(
                "session",
                len(self.sessions),
                f"would be one more than max_sessions ({self.config.max_sessions})",
                "retry later, or start the server with a larger --max-sessions",
            )
        wanted = hello.as_object or hello.object_name
        policy = self.policies.get(wanted)
        if policy is None:
            raise ProtocolError(
                "as_object" if hello.as_object else "object",
                wanted,
                "has no policy on this server",
                f"stream one of {sorted(self.policies)}, or name the policy's object in "
                "as_object for a scan of it",
            )
        rate = policy.env_config.policy_frequency
        if abs(hello.fps - rate) > 1e-6 * rate:
            raise ProtocolError(
                "fps", hello.fps, f"is not the policy's rate ({rate:g} Hz)", "resample to it"
            )
        self._count += 1
        name = f"s{self._count}"
        config = self.config
        place = (hello.object_name, hello.hand_scale, hello.as_object)
        here = sum(isinstance(other.refiner, StreamingRefiner) for other in self.sessions.values())
        if self._pool is None or here <= self._pool.least_sessions:
            refiner: StreamingRefiner | RemoteRefiner = await asyncio.to_thread(
                StreamingRefiner, policy, place[0], hand_scale=place[1], as_object=place[2]
            )
        else:
            refiner = await asyncio.to_thread(self._pool.open, name, policy, *place)
        session = Session(name, hello, policy, refiner, config.queue_size, config.overload)
        if self._sinks is not None:
            session.sink = await asyncio.to_thread(self._sinks, name, hello)
        self.sessions[name] = session
        log.info("session %s: %s at %g Hz", name, hello.object_name, hello.fps)
        return session


async def _work(session: Session, send: Send, connection: ServerConnection) -> None:
    """Runs a session's refinement; a failure that is not the client's ends the session with
    a fatal ``error``."""
    try:
        await session.run(send)
    except ConnectionClosed:
        pass
    except Exception as error:  # a bug or a simulator failure: report it, end this session
        log.exception("session %s failed", session.name)
        await send({**error_message(error), "fatal": True})
        await connection.close(1011, "internal error")


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
