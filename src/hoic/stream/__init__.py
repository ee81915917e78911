"""Live refinement over the network: the `hoic.stream/1` protocol, `hoic serve`'s server, and
its clients (docs/stream.md)."""

from hoic.stream.client import AsyncStreamClient, Replay, StreamClient, StreamError, replay
from hoic.stream.protocol import PROTOCOL, ProtocolError
from hoic.stream.server import ServeConfig, StreamServer

__all__ = [
    "PROTOCOL",
    "AsyncStreamClient",
    "ProtocolError",
    "Replay",
    "ServeConfig",
    "StreamClient",
    "StreamError",
    "StreamServer",
    "replay",
]
