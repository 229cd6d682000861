"""Rollouts and evaluation on a Ray cluster: the same ``RolloutBackend`` as ``EnvPoolBackend``, spread over processes
and machines (install ``webagent[distributed]``; this module imports Ray only when a backend starts).

One ``RayBackend.run(policy, seeds, split)``, read top to bottom:
  1. the driver turns the policy into a ``PolicySnapshot``: the part that changes every call inline (pi_w's logits,
     the greedy flag), the large part (pi_w's lattices; DOMnet's weights and configs) put once into Ray's object
     store under a version key (lattices: one per policy; weights: a hash of the parameters);
  2. the seeds are cut into chunks of ``pages_per_worker`` and handed to whichever worker is free;
  3. a worker (``RolloutWorker``, a Ray actor owning one Chromium with its pages: an ``EnvPoolBackend``) rebuilds the
     policy, fetching the large part only when its version changed, plays the chunk and returns its episodes, each
     with its actor's trace (``Episode.trace``: pi_w's update needs it, and the actor stays in the worker);
  4. a chunk whose worker died (process killed, node lost, browser beyond recovery) is discarded and queued again
     for another worker, and the dead worker is replaced.

Episodes keep the per-episode random generators of ``EnvPoolBackend`` (derived from run seed, split and episode
seed), so which worker plays a seed changes nothing: a Ray run repeats an in-process run with the same seed.
The learner, its optimizer and its checkpoints stay in the driver (the loop of ``wge.py`` is unchanged).
"""

from __future__ import annotations

import asyncio
import hashlib
import os
import socket
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from webagent.core.episode import Episode
from webagent.core.errors import WebAgentError
from webagent.core.goal import Goal
from webagent.core.policy import EpisodeActor, Policy
from webagent.tasks.base import Split
from webagent.tasks.env import RECOVERABLE_ERRORS
from webagent.training.rollouts import EnvPoolBackend


class RayBackendError(WebAgentError, RuntimeError):
    """Ray is not installed, the cluster cannot host the workers asked for, or workers keep dying."""


class RayBackendConfig(BaseModel):
    """How many workers, where, and how much of the cluster each one claims."""

    model_config = ConfigDict(frozen=True)

    workers: int = Field(default=2, ge=1, description="Ray actors, each with its own Chromium")
    pages_per_worker: int = Field(default=1, ge=1, description="pages in each worker's Chromium")
    cpus_per_worker: float = Field(default=1.0, gt=0, description="CPUs Ray reserves per worker (Chromium included)")
    address: str | None = Field(default=None, description="an existing cluster ('auto', 'HOST:6379'); None = local")
    num_cpus: int | None = Field(default=None, ge=1, description="CPUs of a local Ray instance (None: all)")
    max_replacements: int = Field(default=8, ge=0, description="dead workers replaced before a run gives up")
    start_timeout_s: float = Field(default=180.0, gt=0, description="for every worker's Chromium to start")
    close_timeout_s: float = Field(default=30.0, gt=0)

    @property
    def pages(self) -> int:
        return self.workers * self.pages_per_worker


def import_ray() -> Any:
    try:
        import ray
    except ImportError as error:
        raise RayBackendError("the Ray backend needs Ray: pip install 'webagent[distributed]'") from error
    return ray


# ------------------------------------------------------------------------------------------------ policy snapshots


@dataclass(frozen=True)
class PolicySnapshot:
    """What a worker needs to act like the driver's policy right now. ``key`` names the version of ``blob`` (an
    object-store reference), so a worker fetches it only when the key differs from the one it holds."""

    kind: Literal["workflow", "neural", "pickled"]
    key: str
    blob: Any
    greedy: bool = False
    workflow_config: dict[str, Any] | None = None
    logits: list[list[Any]] | None = None  # pi_w: psi per demo and vertex (small, sent every call)


def parameters_key(policy: Any) -> str:
    """A content hash of a NeuralPolicy's configs and weights: equal keys, equal networks."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(policy.featurizer.config.model_dump_json().encode())
    digest.update(policy.model.config.model_dump_json().encode())
    for name, tensor in policy.model.state_dict().items():
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


class SnapshotMaker:
    """Driver side: snapshots of the policies the loop passes in, putting each large part into the store once.

    ``put`` stores an object and returns a reference (``ray.put``). Only the latest blob of each kind is kept
    referenced, so the store holds one network and one set of lattices per run."""

    def __init__(self, put: Callable[[Any], Any]) -> None:
        self._put = put
        self._latest: dict[str, tuple[str, Any, Any]] = {}  # kind -> (key, reference, pinned source object)
        self._pickled = 0

    def _blob(self, kind: str, key: str, make: Callable[[], Any], source: Any) -> Any:
        held = self._latest.get(kind)
        if held is None or held[0] != key:
            held = (key, self._put(make()), source)
            self._latest[kind] = held
        return held[1]

    def snapshot(self, policy: Policy) -> PolicySnapshot:
        from webagent.workflows.policy import WorkflowPolicy  # numpy only

        if isinstance(policy, WorkflowPolicy):
            # The lattices never change after induction; greedy views share the list, so its identity is the
            # version (the list itself is kept referenced, so the id cannot be reused while it is the key).
            key = f"lattices-{id(policy.lattices)}"
            blob = self._blob("workflow", key, lambda: list(policy.lattices), policy.lattices)
            return PolicySnapshot("workflow", key, blob, greedy=policy.config.greedy,
                                  workflow_config=policy.config.model_dump(),
                                  logits=[[row.copy() for row in demo] for demo in policy.logits])
        neural = _neural_policy_class()
        if neural is not None and isinstance(policy, neural):
            from webagent.training.checkpoint import file_bytes

            key = f"domnet-{parameters_key(policy)}"
            blob = self._blob("neural", key, lambda: file_bytes(policy.save, ".pt"), None)
            return PolicySnapshot("neural", key, blob, greedy=policy.greedy)
        # Any other policy (a scripted solver, a baseline) travels whole, every call (it may have changed); it
        # must pickle.
        self._pickled += 1
        return PolicySnapshot("pickled", f"pickled-{self._pickled}", self._put(policy))


def _neural_policy_class() -> type | None:
    """NeuralPolicy if torch is importable (a pi_w-only install may lack it)."""
    try:
        from webagent.policies.neural_policy import NeuralPolicy
    except ImportError:
        return None
    return NeuralPolicy


Fetch = Callable[[Any], Awaitable[Any]]  # awaits a stored object (in a Ray actor: ``await ref``)


class PolicyCache:
    """Worker side: rebuilds policies from snapshots, fetching a large part only when its version changed."""

    def __init__(self) -> None:
        self._key: dict[str, str] = {}
        self._value: dict[str, Any] = {}
        self.fetches = 0  # how many large parts this worker has received (versioning is working when it is low)

    async def _cached(self, snapshot: PolicySnapshot, fetch: Fetch) -> Any:
        if self._key.get(snapshot.kind) != snapshot.key:
            value = await fetch(snapshot.blob)
            if snapshot.kind == "neural":
                from webagent.policies.neural_policy import NeuralPolicy
                from webagent.training.checkpoint import from_file_bytes

                value = from_file_bytes(NeuralPolicy.load, value, ".pt")
            self._key[snapshot.kind], self._value[snapshot.kind] = snapshot.key, value
            self.fetches += 1
        return self._value[snapshot.kind]

    async def policy(self, snapshot: PolicySnapshot, fetch: Fetch) -> Policy:
        """``fetch(reference)`` awaits a stored object (in a Ray actor: ``await ref``)."""
        import numpy as np

        value = await self._cached(snapshot, fetch)
        if snapshot.kind == "workflow":
            from webagent.workflows.policy import WorkflowPolicy, WorkflowPolicyConfig

            policy = WorkflowPolicy(value, WorkflowPolicyConfig(**(snapshot.workflow_config or {})))
            policy.logits = [[np.array(row, dtype=float) for row in demo] for demo in snapshot.logits or []]
            return policy
        if snapshot.kind == "neural":
            from webagent.policies.neural_policy import NeuralPolicy

            return NeuralPolicy(value.featurizer.config, value.model.config, greedy=snapshot.greedy,
                                model=value.model)
        return value


# ------------------------------------------------------------------------------------------------ the worker


class _CountingPolicy:
    """Counts episodes as they start (a worker reports it, so a caller can see that work is in flight)."""

    def __init__(self, policy: Policy, worker: RolloutWorker) -> None:
        self.policy, self.worker = policy, worker

    def start(self, goal: Goal, rng: Any) -> EpisodeActor:
        self.worker.episodes_started += 1
        return self.policy.start(goal, rng)


class RolloutWorker:
    """One Chromium with ``pages`` pages playing chunks of episodes. Runs as a Ray actor (its methods are async, so
    Ray gives it an event loop for Playwright); nothing here imports Ray, so it also runs in-process."""

    def __init__(self, task_spec: str, pages: int, max_steps: int, run_seed: int) -> None:
        self.task_spec, self.pages, self.max_steps, self.run_seed = task_spec, pages, max_steps, run_seed
        self._backend: EnvPoolBackend | None = None
        self._cache = PolicyCache()
        self.episodes_started = 0
        self.episodes_done = 0

    async def start(self) -> dict[str, Any]:
        if self._backend is None:
            self._backend = await EnvPoolBackend.create(self.task_spec, self.pages, self.max_steps, self.run_seed)
        return await self.info()

    async def info(self) -> dict[str, Any]:
        browser = self._backend.pool.browser if self._backend is not None else None
        return {"node": socket.gethostname(), "pid": os.getpid(),
                "browser_pid": browser.pid if browser is not None else None,
                "episodes_started": self.episodes_started, "episodes_done": self.episodes_done,
                "policy_fetches": self._cache.fetches}

    async def run(self, snapshot: PolicySnapshot, seeds: list[int], split: Split) -> list[Episode]:
        """One episode per seed, in seed order, each with its actor's trace (None for actors without one)."""
        await self.start()
        assert self._backend is not None

        async def fetch(reference: Any) -> Any:
            return await reference if hasattr(reference, "__await__") else reference

        policy = _CountingPolicy(await self._cache.policy(snapshot, fetch), self)
        episodes = await self._backend.run(policy, seeds, split)
        self.episodes_done += len(episodes)
        return episodes

    async def close(self) -> None:
        if self._backend is not None:
            await self._backend.close()
            self._backend = None


# ------------------------------------------------------------------------------------------------ the backend


class RayBackend:
    """``RolloutBackend`` over ``config.workers`` Ray actors. Build it with ``RayBackend.start`` (blocking)."""

    def __init__(self, ray: Any, config: RayBackendConfig, task_spec: str, max_steps: int, run_seed: int,
                 owns_ray: bool) -> None:
        self._ray = ray
        self.config = config
        self.task_spec, self.max_steps, self.run_seed = task_spec, max_steps, run_seed
        self._owns_ray = owns_ray
        self._actor_class = ray.remote(RolloutWorker).options(num_cpus=config.cpus_per_worker, max_restarts=0)
        self._snapshots = SnapshotMaker(ray.put)
        self.workers: list[Any] = []
        self.replacements = 0  # dead workers replaced so far
        self.rerun_chunks = 0  # chunks discarded with their worker and played again elsewhere

    @classmethod
    def start(cls, task_spec: str, max_steps: int, run_seed: int, config: RayBackendConfig) -> RayBackend:
        """Join ``config.address`` (or start a local Ray, or reuse the one this process already runs), check the
        cluster has the CPUs, and start every worker's Chromium (errors surface here, not mid-training)."""
        ray = import_ray()
        owns = not ray.is_initialized()
        if owns:
            local = config.address is None
            try:
                ray.init(address=config.address, num_cpus=(config.num_cpus or os.cpu_count()) if local else None,
                         include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as error:
                where = "start a local Ray" if local else f"join the Ray cluster at {config.address}"
                raise RayBackendError(f"cannot {where}: {error}") from error
        backend = cls(ray, config, task_spec, max_steps, run_seed, owns)
        try:
            cpus = float(ray.cluster_resources().get("CPU", 0))
            needed = config.workers * config.cpus_per_worker
            if needed > cpus:
                raise RayBackendError(f"{config.workers} workers x {config.cpus_per_worker} CPUs need {needed:g} "
                                      f"CPUs, the Ray cluster has {cpus:g}: lower the workers or cpus_per_worker")
            backend.workers = [backend._spawn() for _ in range(config.workers)]
            try:
                ray.get([w.start.remote() for w in backend.workers], timeout=config.start_timeout_s)
            except ray.exceptions.GetTimeoutError as error:
                raise RayBackendError(f"the Ray workers' Chromium did not start within {config.start_timeout_s:g} s "
                                      "(is webagent[distributed] and a Chromium installed on every node?)") from error
            except ray.exceptions.RayTaskError as error:
                raise error.as_instanceof_cause() from None  # e.g. no Chromium on a node: the browser's own error
        except BaseException:
            backend._shutdown_now()
            raise
        return backend

    def _spawn(self) -> Any:
        return self._actor_class.remote(self.task_spec, self.config.pages_per_worker, self.max_steps,
                                        self.run_seed)

    def _worker_lost(self, error: BaseException) -> bool:
        """True when the worker, not the policy, failed: its process or node died, or its browser could not be
        brought back. Anything else (a bug, an invalid action) is the caller's error and propagates."""
        exceptions = self._ray.exceptions
        if isinstance(error, (exceptions.RayActorError, exceptions.WorkerCrashedError, exceptions.ObjectLostError)):
            return True
        return isinstance(error, exceptions.RayTaskError) and isinstance(error.cause, RECOVERABLE_ERRORS)

    def _replace(self, worker: Any) -> Any:
        self.replacements += 1
        if self.replacements > self.config.max_replacements:
            raise RayBackendError(f"{self.replacements} Ray workers died (max_replacements = "
                                  f"{self.config.max_replacements}): the cluster or the task is failing")
        self._ray.kill(worker, no_restart=True)  # it may be alive with a dead browser: free its CPUs
        fresh = self._spawn()  # its Chromium starts on its first chunk
        self.workers[self.workers.index(worker)] = fresh
        return fresh

    async def run(self, policy: Policy, seeds: list[int], split: Split) -> list[Episode]:
        snapshot = self._snapshots.snapshot(policy)
        size = self.config.pages_per_worker
        queue = deque((start, seeds[start:start + size]) for start in range(0, len(seeds), size))
        done: dict[int, list[Episode]] = {}
        idle = list(self.workers)
        in_flight: dict[asyncio.Future[Any], tuple[Any, tuple[int, list[int]]]] = {}
        while queue or in_flight:
            while queue and idle:
                worker, chunk = idle.pop(), queue.popleft()
                future = asyncio.wrap_future(worker.run.remote(snapshot, chunk[1], split).future())
                in_flight[future] = (worker, chunk)
            finished, _ = await asyncio.wait(in_flight, return_when=asyncio.FIRST_COMPLETED)
            for future in finished:
                worker, chunk = in_flight.pop(future)
                error = future.exception()
                if error is None:
                    done[chunk[0]] = future.result()
                    idle.append(worker)
                elif self._worker_lost(error):
                    queue.appendleft(chunk)  # its episodes are lost with it: play them again elsewhere
                    self.rerun_chunks += 1
                    idle.append(self._replace(worker))
                else:
                    raise error.as_instanceof_cause() if isinstance(error, self._ray.exceptions.RayTaskError) \
                        else error
        return [episode for start in sorted(done) for episode in done[start]]

    async def info(self) -> list[dict[str, Any]]:
        """Per worker: node, pid, Chromium pid, episodes started/done, large policy parts fetched."""
        return list(await asyncio.gather(*(asyncio.wrap_future(w.info.remote().future()) for w in self.workers)))

    async def close(self) -> None:
        closing = [asyncio.wrap_future(w.close.remote().future()) for w in self.workers]
        if closing:
            await asyncio.wait(closing, timeout=self.config.close_timeout_s)  # let Chromium exit cleanly
        self._shutdown_now()

    def _shutdown_now(self) -> None:
        for worker in self.workers:
            self._ray.kill(worker, no_restart=True)
        self.workers = []
        if self._owns_ray:
            self._ray.shutdown()
            self._owns_ray = False
