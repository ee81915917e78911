"""Refinement in worker processes, so that the sessions of one server use every core.

Python runs one thread at a time in a process, and most of a refinement step is Python and
numpy: refiners in threads of the server's process would share one core. `WorkerPool` starts
worker processes instead; each hosts the refiners of the sessions given to it (the one with the
fewest) and runs their calls one at a time. `RemoteRefiner` is a session's handle on its
refiner there, with the calls a session makes of a `hoic.refine.StreamingRefiner`.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import threading
from multiprocessing.connection import Connection
from typing import Any

from hoic.errors import ConfigError, HoicError, SequenceError
from hoic.policy import Policy
from hoic.refine import StreamingRefiner
from hoic.refine.control import RefinedFrame
from hoic.scene.build import build_scene, home_state
from hoic.scene.state import HandObjectState


def warm_up(policy: Policy) -> None:
    """Refines a few still frames with a policy, so that its compiled kernels are loaded
    before a session needs them (else its first refined frames wait for them)."""
    refiner = StreamingRefiner(policy, policy.object_name)
    still = home_state(build_scene(policy.object_name))
    for _ in range(refiner.warmup + refiner.lookahead + 2):
        refiner.push(still)


def _state(refiner: StreamingRefiner) -> tuple[int, int]:
    return refiner.num_frames, refiner.resets


def _serve_calls(connection: Connection, policies: dict[str, Policy]) -> None:
    """A worker process: runs the calls on its sessions' refiners until told to stop."""
    for policy in policies.values():
        warm_up(policy)
    connection.send(("ready", None))
    refiners: dict[str, StreamingRefiner] = {}
    while True:
        try:
            call, name, args = connection.recv()
        except EOFError:  # the server is gone
            return
        if call == "stop":
            return
        try:
            if call == "open":
                policy_name, object_name, hand_scale, as_object = args
                refiner = StreamingRefiner(
                    policies[policy_name], object_name, hand_scale=hand_scale, as_object=as_object
                )
                refiners[name] = refiner
                result: Any = (refiner.fps, refiner.lookahead, refiner.warmup, refiner.as_object)
            elif call == "push":
                refiner = refiners[name]
                result = (
                    refiner.push(*args[:2], timestamp=args[2], valid=args[3]),
                    _state(refiner),
                )
            elif call == "prepare":
                refiners[name].prepare()
                result = None
            elif call == "flush":
                result = (refiners[name].flush(), _state(refiners[name]))
            else:  # close
                refiners.pop(name, None)
                result = None
        except SequenceError as error:  # sent as its fields: its constructor takes four
            connection.send(("sequence", (error.field, error.problem, error.fix, error.frame)))
        except HoicError as error:
            connection.send(("config", str(error)))
        except Exception as error:  # a bug: reported to the session, the worker goes on
            connection.send(("failed", f"{type(error).__name__}: {error}"))
        else:
            connection.send(("ok", result))


class _Worker:
    """One worker process and the pipe to it (one call at a time)."""

    def __init__(self, context: Any, policies: dict[str, Policy]) -> None:
        self.connection, child = context.Pipe()
        self.process = context.Process(
            target=_serve_calls, args=(child, policies), name="hoic-refine", daemon=True
        )
        self.process.start()
        child.close()
        self.lock = threading.Lock()
        self.sessions = 0

    def wait_ready(self) -> None:
        kind, _ = self.connection.recv()
        if kind != "ready":
            raise RuntimeError("a refinement worker failed to start")

    def call(self, call: str, name: str, args: Any = None) -> Any:
        with self.lock:
            self.connection.send((call, name, args))
            kind, result = self.connection.recv()
        if kind == "sequence":
            raise SequenceError(*result)
        if kind == "config":
            raise ConfigError(result)
        if kind == "failed":
            raise RuntimeError(f"the refinement worker failed: {result}")
        return result

    def stop(self) -> None:
        with self.lock, contextlib.suppress(BrokenPipeError, OSError):  # it is gone already
            self.connection.send(("stop", "", None))
        self.process.join(10)
        if self.process.is_alive():
            self.process.kill()


class WorkerPool:
    """Worker processes that host the sessions' refiners.

    Args:
        policies: The served policies, by object name.
        count: Worker processes (≥ 1).
    """

    def __init__(self, policies: dict[str, Policy], count: int) -> None:
        context = multiprocessing.get_context("spawn")  # no fork of a threaded server
        self._workers = [_Worker(context, policies) for _ in range(count)]
        for worker in self._workers:
            worker.wait_ready()

    @property
    def least_sessions(self) -> int:
        """The sessions of the worker that has the fewest."""
        return min(worker.sessions for worker in self._workers)

    def open(
        self,
        name: str,
        policy: Policy,
        object_name: str,
        hand_scale: float,
        as_object: str | None,
    ) -> RemoteRefiner:
        """A refiner for a new session, on the worker with the fewest sessions."""
        worker = min(self._workers, key=lambda w: w.sessions)
        return RemoteRefiner(worker, name, (policy.object_name, object_name, hand_scale, as_object))

    def stop(self) -> None:
        """Stops the workers (their sessions end)."""
        for worker in self._workers:
            worker.stop()


class RemoteRefiner:
    """A session's `StreamingRefiner` in a worker process (the calls a session makes)."""

    def __init__(self, worker: _Worker, name: str, args: tuple) -> None:
        self._worker, self._name = worker, name
        self.fps, self.lookahead, self.warmup, self.as_object = worker.call("open", name, args)
        worker.sessions += 1
        self.num_frames, self.resets = 0, 0
        self._open = True

    def push(
        self,
        frame: HandObjectState | None,
        index: int | None = None,
        *,
        timestamp: float | None = None,
        valid: bool = True,
    ) -> list[RefinedFrame]:
        out, (self.num_frames, self.resets) = self._worker.call(
            "push", self._name, (frame, index, timestamp, valid)
        )
        return out

    def prepare(self) -> None:
        self._worker.call("prepare", self._name)

    def flush(self) -> list[RefinedFrame]:
        out, (self.num_frames, self.resets) = self._worker.call("flush", self._name)
        return out

    def close(self) -> None:
        """Frees the refiner in its worker."""
        if self._open:
            self._open = False
            self._worker.sessions -= 1
            self._worker.call("close", self._name)
