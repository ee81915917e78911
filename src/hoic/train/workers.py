"""Where the rollout workers run: local processes, or Ray actors on a cluster. Either way one
message per worker and iteration goes each way: the policy out, a whole `Segment` back."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import traceback
from multiprocessing.connection import Connection
from typing import Any, Protocol

from numpy.typing import NDArray

from hoic.errors import HoicError
from hoic.train.config import Backend, TrainConfig
from hoic.train.rollout import EnvFactory, RolloutWorker, Segment


class WorkerError(HoicError):
    """A rollout worker failed; the message carries its traceback."""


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
        connection.send(("ready", None))
    except Exception:
        connection.send(("error", traceback.format_exc()))
        return
    while True:
        message = connection.recv()
        if message is None:
            return
        try:
            connection.send(("segment", worker.collect(*message)))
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
        for connection in self._connections:
            self._receive(connection)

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
        return [self._receive(connection) for connection in self._connections]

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
        self._connections, self._processes = [], []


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
