"""The `hoic serve` and `hoic stream` commands: live refinement over the network."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from hoic.cli_args import check_output, positive_int
from hoic.constants import BUILTIN_OBJECTS

if TYPE_CHECKING:
    from hoic.render.view import LiveSession
    from hoic.stream.protocol import Hello


def _serve(args: argparse.Namespace) -> None:
    from hoic.policy import Policy
    from hoic.policy.bundled_policies import resolve_policy
    from hoic.stream import PROTOCOL, ServeConfig, StreamServer

    config = ServeConfig(
        host=args.host,
        port=args.port,
        allow_remote=args.allow_remote,
        queue_size=args.queue_size,
        overload=args.overload,
        max_sessions=args.max_sessions,
        workers=args.workers,
    )
    policies = [Policy.load(resolve_policy(spec)) for spec in args.policy or BUILTIN_OBJECTS]
    viewer = None
    if args.view is not None:
        from hoic.render.view import Viewer

        viewer = Viewer(host=args.host, port=args.view)
        print(f"live view of the sessions at {viewer.url}", flush=True)

        def sinks(name: str, hello: Hello) -> LiveSession:
            return viewer.live_session(name, hello.object_name, hello.hand_scale)

    server = StreamServer(policies, config, sinks if viewer is not None else None)
    # the sessions' refinement threads hand the interpreter to the network thread within
    # 1 ms instead of Python's default 5 ms: a frame that arrives mid-step waits less
    sys.setswitchinterval(1e-3)
    print(f"loading {', '.join(server.policies)} ...", flush=True)

    def listening() -> None:
        print(f"serving {PROTOCOL} on {server.url} (Ctrl-C stops)", flush=True)

    async def serve_until_stopped() -> None:
        # SIGTERM stops the loop as `stop` does; a KeyboardInterrupt raised by a signal handler
        # at any point inside the loop could leave a thread waiting for ever on shutdown
        # (Windows event loops have no signal handlers: there SIGTERM ends the process)
        with contextlib.suppress(NotImplementedError):
            asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, server.stop)
        await server.serve_forever(listening)

    try:
        asyncio.run(serve_until_stopped())
    except KeyboardInterrupt:
        pass  # Ctrl-C: asyncio cancelled the serving task, which closed the sessions
    finally:
        if viewer is not None:
            viewer.close()
    print("stopped")


def _replay(args: argparse.Namespace) -> None:
    import numpy as np

    from hoic.data import is_refined_sequence, load_sequence, save_sequence
    from hoic.io_utils import write_json_atomic
    from hoic.stream import replay

    check_output(args.out, [args.file], args.overwrite, is_refined_sequence)
    sequence = load_sequence(args.file, max_frames=args.max_frames)
    result = replay(
        sequence, args.url, realtime=args.realtime, binary=args.msgpack, overload=args.overload
    )
    path = save_sequence(result.refined.sequence, args.out)
    added = result.added_ms
    numbers = {
        "frames": sequence.num_frames,
        "dropped": result.dropped,
        "errors": len(result.errors),
        "resets": result.refined.num_resets,
        "added_ms_p50": float(np.percentile(added, 50)) if added.size else None,
        "added_ms_p99": float(np.percentile(added, 99)) if added.size else None,
    }
    print(
        f"wrote {path} ({numbers['frames']} frames, {numbers['resets']} resets, "
        f"{numbers['dropped']} dropped by the server, {numbers['errors']} errors)"
    )
    if args.realtime and added.size:
        print(
            f"latency beyond the look-ahead: p50 {numbers['added_ms_p50']:.1f} ms, "
            f"p99 {numbers['added_ms_p99']:.1f} ms"
        )
    for error in result.errors[:5]:
        print(f"server error: {error.get('message')}")
    if args.json is not None:
        write_json_atomic(args.json, numbers)


def add_stream_commands(
    commands: argparse._SubParsersAction,
    add: Callable[..., argparse.ArgumentParser],
    max_frames_option: Callable[[argparse.ArgumentParser], None],
) -> None:
    """Adds `hoic serve` and `hoic stream replay` to the command's subparsers."""
    serve = add(
        commands,
        "serve",
        _serve,
        "refine live trackers' streams over WebSocket (protocol hoic.stream/1, docs/stream.md)",
    )
    serve.add_argument(
        "--policy",
        action="append",
        metavar="NAME|PATH",
        help="a policy to serve (repeat for several objects; default: the bundled box, bottle "
        "and banana)",
    )
    serve.add_argument("--host", default="127.0.0.1", help="interface (default: loopback)")
    serve.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0: any)")
    serve.add_argument(
        "--allow-remote",
        action="store_true",
        help="allow a --host other than loopback (every machine that reaches it may stream)",
    )
    serve.add_argument(
        "--queue-size",
        type=positive_int,
        default=90,
        help="frames a session may have waiting (default 90: 3 s at 30 Hz)",
    )
    serve.add_argument(
        "--overload",
        choices=("drop-oldest", "block"),
        default="drop-oldest",
        help="a full queue drops its oldest frame (refined as lost) or stops reading "
        "(default drop-oldest; a session's hello may choose)",
    )
    serve.add_argument(
        "--max-sessions", type=positive_int, default=16, help="sessions at once (default 16)"
    )
    serve.add_argument(
        "--view",
        type=int,
        metavar="PORT",
        help="also serve a live 3-D view of the sessions in the browser on this port (on --host)",
    )
    serve.add_argument(
        "--workers",
        type=int,
        help="processes that refine sessions beside the server's own (default: one per core "
        "beyond the first; 0: none, every session in the server's process)",
    )

    stream = commands.add_parser("stream", help="clients of hoic serve")
    actions = stream.add_subparsers(dest="action", required=True, metavar="ACTION")
    replay = add(
        actions,
        "replay",
        _replay,
        "stream a sequence file to a server and write what comes back (equal to hoic refine)",
    )
    replay.add_argument("file", type=Path, help="kinematic .npz sequence")
    replay.add_argument("--url", default="ws://127.0.0.1:8765", help="the server")
    replay.add_argument("--out", required=True, type=Path, help="output .npz (hoic.sequence/1)")
    replay.add_argument(
        "--realtime",
        action="store_true",
        help="send at the file's frame rate, as a live tracker (default: as fast as the server "
        "takes them, nothing dropped)",
    )
    replay.add_argument(
        "--overload",
        choices=("drop-oldest", "block"),
        help="the session's overload policy (default: block, or the server's with --realtime)",
    )
    replay.add_argument("--msgpack", action="store_true", help="MessagePack instead of JSON")
    replay.add_argument("--json", type=Path, help="write frames, drops and latency here")
    replay.add_argument(
        "--overwrite", action="store_true", help="replace an existing --out of another kind"
    )
    max_frames_option(replay)
