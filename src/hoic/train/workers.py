"""Where the rollout workers run: local processes, or Ray actors on a cluster. Either way one
message per worker and iteration goes each way: the policy out, a whole `Segment` back (a local
worker leaves its observations and actions in shared memory)."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import multiprocessing as mp
import os
import signal
import traceback
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from hoic.errors import HoicError
from hoic.train.config import Backend, TrainConfig
from hoic.train.rollout import EnvFactory, RolloutWorker, Segment

logger = logging.getLogger(__name__)

_SHARED_MEMORY_FOLDER = "/dev/shm"  # where POSIX shared memory lives on Linux
_LEFT_IN_SHARED_MEMORY = np.empty((0, 0, 0), dtype=np.float32)
"""What a segment's observations and actions are while they travel without their data."""


class WorkerError(HoicError):
    """A rollout worker failed; the message carries its traceback."""


def _float32_bytes(shape: tuple[int, ...]) -> int:
    return int(np.prod(shape)) * 4


class SharedTransitions:
    """One worker's observations (T, M, O) and actions (T, M, A), float32, in shared memory.

    They are nearly all of a segment's bytes (65 MB a worker at the defaults): the learner's
    wait for two workers' segments after the slower one finished took a median 177 ms with
    them pickled through the pipes, 55 ms with them copied out of shared memory
    (`benchmarks/bench_handover.py`).

    Args:
        shapes: The observations' and the actions' shapes.
        name: The block to attach to; None creates one (the learner, which owns it).
    """

    def __init__(
        self, shapes: tuple[tuple[int, ...], tuple[int, ...]], name: str | None = None
    ) -> None:
        sizes = [_float32_bytes(shape) for shape in shapes]
        if name is None:
            self.memory = SharedMemory(create=True, size=sum(sizes))
        else:
            self.memory = SharedMemory(name=name)
        self.arrays = (
            np.ndarray(shapes[0], np.float32, buffer=self.memory.buf),
            np.ndarray(shapes[1], np.float32, buffer=self.memory.buf, offset=sizes[0]),
        )

    @staticmethod
    def fits(shapes: list[tuple[tuple[int, ...], tuple[int, ...]]]) -> bool:
        """Whether the blocks fit the free shared memory, with a quarter to spare (writing
        past a full ``/dev/shm``, 64 MB in a default Docker container, kills the process)."""
        try:
            stat = os.statvfs(_SHARED_MEMORY_FOLDER)
        except OSError:
            return False
        needed = sum(_float32_bytes(shape) for pair in shapes for shape in pair)
        return 1.25 * needed <= stat.f_bavail * stat.f_frsize

    def close(self, unlink: bool = False) -> None:
        """Detaches this process (and frees the block when `unlink`)."""
        self.arrays = ()
        self.memory.close()
        if unlink:
            self.memory.unlink()


def _shared_blocks(
    shapes: list[tuple[tuple[int, ...], tuple[int, ...]]],
) -> list[SharedTransitions]:
    """A block for each worker's `transition_shapes`, or none where shared memory is short or
    unavailable (the segments then travel through the pipes)."""
    if not SharedTransitions.fits(shapes):
        logger.info("too little free shared memory: segments travel through pipes")
        return []
    blocks: list[SharedTransitions] = []
    try:
        for pair in shapes:
            blocks.append(SharedTransitions(pair))
    except OSError as error:
        for block in blocks:
            block.close(unlink=True)
        logger.info("no shared memory (%s): segments travel through pipes", error)
        return []
    return blocks


class WorkerPool(Protocol):
    """Runs one collection on every worker."""

    def collect(
        self, policy_state: dict[str, NDArray], normalizer_state: dict[str, NDArray], iteration: int
    ) -> list[Segment]:
        """Returns every worker's segment of this iteration, in worker order."""
        ...

    def close(self) -> None:
        """Stops the workers."""
        ...


def _serve(connection: Connection, args: tuple[Any, ...]) -> None:
    """A local worker process: builds its `RolloutWorker` and answers collect requests."""
    for stop in (signal.SIGINT, signal.SIGTERM):  # the learner's to handle: it stops the workers
        signal.signal(stop, signal.SIG_IGN)
    try:
        worker = RolloutWorker(*args)
        connection.send(("ready", worker.transition_shapes))
        name = connection.recv()  # the learner's block for this worker, or None: use the pipe
        shared = None if name is None else SharedTransitions(worker.transition_shapes, name)
    except Exception:
        connection.send(("error", traceback.format_exc()))
        return
    while True:
        message = connection.recv()
        if message is None:
            if shared is not None:
                shared.close()
            return
        try:
            if shared is None:
                segment = worker.collect(*message)
            else:
                segment = worker.collect(*message, out=shared.arrays)
                segment = dataclasses.replace(
                    segment, observations=_LEFT_IN_SHARED_MEMORY, actions=_LEFT_IN_SHARED_MEMORY
                )
            connection.send(("segment", segment))
        except Exception:
            connection.send(("error", traceback.format_exc()))


class LocalPool:
    """Worker processes on this machine (spawned, so that no simulator or thread state is
    shared with the learner).

    Args:
        make_env: Builds one env (pickled to each worker).
        config: The run's configuration (`workers` processes).
    """

    def __init__(self, make_env: EnvFactory, config: TrainConfig):
        context = mp.get_context("spawn")
        self._connections: list[Connection] = []
        self._processes = []
        self._shared: list[SharedTransitions] = []
        for index in range(config.workers):
            parent, child = context.Pipe()
            process = context.Process(
                target=_serve,
                args=(child, (make_env, config, index)),
                daemon=True,
                name=f"hoic-rollout-{index}",
            )
            process.start()
            child.close()
            self._connections.append(parent)
            self._processes.append(process)
        self._shared = _shared_blocks([self._receive(c) for c in self._connections])
        for k, connection in enumerate(self._connections):
            connection.send(self._shared[k].memory.name if self._shared else None)

    def _receive(self, connection: Connection) -> Any:
        try:
            kind, payload = connection.recv()
        except EOFError:
            self.close()
            raise WorkerError("a rollout worker exited unexpectedly") from None
        if kind == "error":
            self.close()
            raise WorkerError(f"a rollout worker failed:\n{payload}")
        return payload

    def collect(
        self, policy_state: dict[str, NDArray], normalizer_state: dict[str, NDArray], iteration: int
    ) -> list[Segment]:
        """Returns every worker's segment of this iteration, in worker order."""
        for connection in self._connections:
            connection.send((policy_state, normalizer_state, iteration))
        segments = [self._receive(connection) for connection in self._connections]
        if not self._shared:
            return segments
        return [
            dataclasses.replace(
                segment, observations=shared.arrays[0].copy(), actions=shared.arrays[1].copy()
            )
            for segment, shared in zip(segments, self._shared, strict=True)
        ]

    def close(self) -> None:
        """Stops the workers."""
        for connection in self._connections:
            with contextlib.suppress(BrokenPipeError, OSError):
                connection.send(None)
        for process in self._processes:
            # An idle worker exits at once; one stopped mid-collection (Ctrl-C) is blocked
            # sending a segment nobody reads any more.
            process.join(timeout=2)
            if process.is_alive():
                process.kill()
        for shared in self._shared:
            shared.close(unlink=True)
        self._connections, self._processes, self._shared = [], [], []


class RayPool:
    """Workers as Ray actors (one CPU each); each call ships a whole segment.

    Args:
        make_env: Builds one env (put in Ray's object store once).
        config: The run's configuration (`workers` actors, `ray_address`).
    """

    def __init__(self, make_env: EnvFactory, config: TrainConfig):
        try:
            import ray
        except ImportError as error:
            raise HoicError("the Ray backend needs Ray: pip install 'hoic[cluster]'") from error
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            ray.init(address=config.ray_address, log_to_driver=False)
        actor = ray.remote(num_cpus=1)(RolloutWorker)
        shared = ray.put(make_env)
        self._actors = [actor.remote(shared, config, index) for index in range(config.workers)]
        try:  # as `LocalPool`: every worker has built its envs before the first collection
            ray.get([a.__ray_ready__.remote() for a in self._actors])
        except ray.exceptions.RayError as error:
            self.close()
            raise WorkerError(f"a Ray rollout worker failed to start: {error}") from error

    def collect(
        self, policy_state: dict[str, NDArray], normalizer_state: dict[str, NDArray], iteration: int
    ) -> list[Segment]:
        """Returns every worker's segment of this iteration, in worker order."""
        ray = self._ray
        policy, normalizer = ray.put(policy_state), ray.put(normalizer_state)
        try:
            return ray.get([a.collect.remote(policy, normalizer, iteration) for a in self._actors])
        except ray.exceptions.RayError as error:
            raise WorkerError(f"a Ray rollout worker failed: {error}") from error

    def close(self) -> None:
        """Stops the actors (and the local Ray instance this pool started)."""
        for actor in self._actors:
            self._ray.kill(actor)
        self._actors = []
        if self._started:
            self._ray.shutdown()


def start_pool(make_env: EnvFactory, config: TrainConfig) -> WorkerPool:
    """Starts the workers of `config.backend`."""
    if config.backend is Backend.RAY:
        return RayPool(make_env, config)
    return LocalPool(make_env, config)
