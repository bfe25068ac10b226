"""The TorchRL env's scenarios on Ray workers (`collector.backend: ray`): distributed collection
with the learner in the driver.

The same split as acsla/env_workers.py, on a cluster: each of `collector.num_workers` Ray actors
(acsla.cluster's workers: started, and checked to run this checkout's acsla, as for `acsla
evaluate --backend ray`) holds one ScenarioBatch over a contiguous slice of the B scenarios, and
runs its methods on request; the env joins the slices' arrays along the batch. The policy runs in
the driver on the whole batch's observations, so the SASF actors, the teacher's labels and the
replay stay exactly those of a local run: the same seeds give the same trajectories bit for bit,
and a checkpoint taken with one backend resumes with the other.

Why not TorchRL's RayCollector: it runs copies of the policy in the workers and hands the learner
batches of frames, so the learner's network would act with a lag of up to a batch, the teacher's
DAgger labels would have to travel with the frames, and a resumed run could not continue exactly
where it stopped (its workers' policy copies and queues are not in the checkpoint). Here only
the scenarios move; acting, labelling and learning are the training script's own.

A worker's ScenarioBatch lives in its actor process. An actor that dies is not restarted with its
scenarios' state (the episodes in flight cannot be rebuilt): the env raises EnvWorkerError naming
the worker, and the run resumes from its last checkpoint (`acsla train ... --resume`).
"""
from __future__ import annotations

import uuid
from typing import Any

from acsla.env_workers import EnvWorkerError, join, part, split

CONFIG_FIELDS = {"--address": "collector.address", "--workers": "collector.num_workers", "--backend": "collector.backend"}  # acsla.cluster's options
_BATCHES: dict[str, Any] = {}  # in a worker process: token -> its ScenarioBatch


def _open(token: str, scenario, indices: range, seed: int) -> dict:
    """Worker side: build the slice's scenarios; their observation layout."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from acsla.scenario_batch import ScenarioBatch

    batch = _BATCHES[token] = ScenarioBatch(scenario, indices, seed)
    return batch.observation_layout()


def _run(token: str, method: str, args: tuple) -> Any:
    """Worker side: ScenarioBatch.`method` on this worker's slice."""
    batch = _BATCHES.get(token)
    if batch is None:  # the actor was restarted by Ray: its scenarios' state is gone
        raise EnvWorkerError("this Ray worker was restarted and no longer holds its scenarios")
    return getattr(batch, method)(*args)


def _close(token: str) -> None:
    _BATCHES.pop(token, None)


class RayEnvWorkers:
    """`workers` Ray actors, each holding a ScenarioBatch over one slice of the `num_envs`
    scenarios; the interface of acsla.env_workers.SplitBatch."""

    def __init__(self, scenario, num_envs: int, seed: int, workers: int, address: str | None = None):
        from acsla.cluster import executor
        from acsla.config import ConfigError

        try:
            self._executor = executor("ray", address, workers, quiet=True)
        except ConfigError as err:  # a bad address or cluster, named by the training config's fields
            raise ConfigError(CONFIG_FIELDS.get(err.field, err.field), err.rule) from None
        self._ray = self._executor.ray
        self._actors = self._executor.actors
        self.slices = split(num_envs, workers)
        self._token = uuid.uuid4().hex
        self._broken: str | None = None
        try:
            layouts = self._gather([actor.call.remote(_open, self._token, scenario, indices, seed) for actor, indices in zip(self._actors, self.slices)])
        except BaseException:
            self.close()
            raise
        self.layout = {key: ((num_envs, *shape[1:]), dtype) for key, (shape, dtype) in layouts[0].items()}

    def observation_layout(self) -> dict:
        """The whole batch's observation arrays: (B, N, ...) shape and dtype per key."""
        return self.layout

    @property
    def pids(self) -> list[int]:
        return list(self._executor.pids) if self._executor is not None else []

    def call(self, method: str, *args) -> Any:
        """ScenarioBatch.`method` on every slice, as SplitBatch.call (numpy arguments split along
        the batch, results joined)."""
        if self._broken is not None:
            raise EnvWorkerError(self._broken)
        refs = [actor.call.remote(_run, self._token, method, part(args, indices)) for actor, indices in zip(self._actors, self.slices)]
        return join(self._gather(refs))

    def _gather(self, refs: list) -> list:
        """The workers' replies in order; a dead worker is an EnvWorkerError naming it, an error
        inside one is raised as itself (Ray wraps it; its cause is the original)."""
        ray = self._ray
        try:
            return ray.get(refs)
        except ray.exceptions.RayActorError as err:
            k = next((k for k, ref in enumerate(refs) if _failed(ray, ref)), None)
            where = f"Ray env worker {k} (scenarios {self.slices[k].start}-{self.slices[k].stop - 1})" if k is not None else "a Ray env worker"
            self._broken = f"{where} died ({type(err).__name__}); the env cannot continue: resume the run from its last checkpoint"
            raise EnvWorkerError(self._broken) from None
        except ray.exceptions.RayTaskError as err:
            cause = err.cause if getattr(err, "cause", None) is not None else err
            if isinstance(cause, EnvWorkerError):
                self._broken = f"{cause}; resume the run from its last checkpoint"
                raise EnvWorkerError(self._broken) from None
            raise cause from None

    def close(self) -> None:
        """End the actors (and the local Ray instance, if this env started it)."""
        if self._executor is None:
            return
        executor, self._executor = self._executor, None
        try:
            self._ray.get([actor.call.remote(_close, self._token) for actor in self._actors], timeout=5.0)
        except Exception:  # noqa: BLE001 (a dead worker: killed below anyway)
            pass
        executor.shutdown(wait=False)


def _failed(ray, ref) -> bool:
    try:
        ray.get(ref, timeout=0)
    except ray.exceptions.RayActorError:
        return True
    except Exception:  # noqa: BLE001
        return False
    return False
