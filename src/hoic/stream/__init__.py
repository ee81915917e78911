"""Live refinement over the network: the `hoic.stream/1` protocol, `hoic serve`'s server, and
its clients (docs/stream.md)."""

from hoic.stream.client import AsyncClient, Client, Replay, StreamError, replay
from hoic.stream.protocol import PROTOCOL, ProtocolError
from hoic.stream.server import ServeConfig, StreamServer

__all__ = [
    "PROTOCOL",
    "AsyncClient",
    "Client",
    "ProtocolError",
    "Replay",
    "ServeConfig",
    "StreamError",
    "StreamServer",
    "replay",
]
