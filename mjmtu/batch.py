"""Batches of independent strides (other exo stiffness, other morphology, other inputs) spread over
worker processes.

Any ``concurrent.futures.Executor`` that runs tasks in other processes works: the default
``ProcessPoolExecutor`` on the local cores, or a cluster's (Dask's ``Client.get_executor()``, Ray's).
Thread pools are refused: MuJoCo's actuator callbacks are global to a process, so two strides cannot
install them at once in one process. Each task is a deterministic simulation of its own, so a batch
gives bit-identical results whatever the executor, the number of workers or the chunking.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .actuator import default_implementation
from .clutch import ClutchTiming
from .data import StrainProfile, StrideData
from .errors import InputError
from .model import ShankFootModel, load_model, to_xml, with_overrides
from .mtu import MuscleTendonParameters
from .stride import StrideResult, run_stride


@dataclass(frozen=True)
class StrideTask:
    """One stride of a batch: what differs from the batch's base model and inputs.

    exo_stiffness (N·m/rad) and muscle replace the model's; mode, activation, target_force_n, strain
    and clutch are passed to :func:`mjmtu.stride.run_stride` ("auto" clutch by default).
    """

    exo_stiffness: float | None = None
    muscle: MuscleTendonParameters | None = None
    mode: str = "strain"
    activation: np.ndarray | None = None
    target_force_n: np.ndarray | None = None
    strain: StrainProfile | None = None
    clutch: ClutchTiming | str | None = "auto"
    label: str = field(default="", compare=False)


def _run_chunk(xml: str, stride: StrideData, tasks: Sequence[StrideTask], callbacks: str) -> list[StrideResult]:
    """Run some tasks one after another in this process (a top-level function so workers can run it).
    The batch's model is parsed once per process; each task gets a copy with its own parameters."""
    results = []
    base = _parsed(xml)
    for task in tasks:
        m = with_overrides(base, exo_stiffness=task.exo_stiffness, muscle=task.muscle)
        results.append(run_stride(
            m, stride, mode=task.mode, strain=task.strain, activation=task.activation,
            target_force_n=task.target_force_n, clutch=task.clutch, callbacks=callbacks,
        ))
    return results


_parsed_models: dict[str, ShankFootModel] = {}


def _parsed(xml: str) -> ShankFootModel:
    """The batch's base model, compiled once per worker process (tasks never modify it: overrides
    and a clutch edit copies of it)."""
    if xml not in _parsed_models:
        _parsed_models.clear()  # one batch model at a time is enough
        _parsed_models[xml] = load_model(xml=xml)
    return _parsed_models[xml]


def _chunks(items: Sequence, n: int) -> list[Sequence]:
    """Split into n nearly equal consecutive pieces (no empty ones)."""
    n = max(1, min(n, len(items)))
    bounds = np.linspace(0, len(items), n + 1).round().astype(int)
    return [items[a:b] for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def check_process_executor(executor: object) -> None:
    """Refuse thread pools: MuJoCo's actuator callbacks are global to a process, so two strides in one
    process cannot install them at once."""
    if isinstance(executor, cf.ThreadPoolExecutor):
        raise InputError("batches and sweeps need a process-based executor: MuJoCo's callbacks are global to a process")


def default_executor() -> cf.ProcessPoolExecutor:
    """A process pool on all local cores."""
    return cf.ProcessPoolExecutor(max_workers=os.cpu_count() or 1)


def run_batch(
    m: ShankFootModel,
    stride: StrideData,
    tasks: Iterable[StrideTask],
    *,
    executor: cf.Executor | None | str = "default",
    chunks_per_worker: int = 4,
    callbacks: str | None = None,
) -> list[StrideResult]:
    """Run every task's stride and return the results in task order.

    ``executor``: "default" makes a process pool on all local cores for this call; None runs serially
    in this process; any process-based Executor is used as given (and not shut down). Tasks are sent in
    chunks (``chunks_per_worker`` per worker) so that inter-process traffic stays small against a
    millisecond stride, while several chunks a worker let a worker that another process slows down
    take fewer of them.
    """
    tasks = list(tasks)
    callbacks = callbacks or default_implementation()
    check_process_executor(executor)
    xml = to_xml(m)
    if executor is None or not tasks:
        return _run_chunk(xml, stride, tasks, callbacks)
    own = executor == "default"
    pool = default_executor() if own else executor
    try:
        workers = getattr(pool, "_max_workers", None) or os.cpu_count() or 1
        pieces = _chunks(tasks, workers * chunks_per_worker)
        futures = [pool.submit(_run_chunk, xml, stride, piece, callbacks) for piece in pieces]
        return [r for f in futures for r in f.result()]
    finally:
        if own:
            pool.shutdown()
