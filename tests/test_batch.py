"""Batches of strides: same results serially and over worker processes."""

import concurrent.futures as cf

import numpy as np
import pytest

from mjmtu.batch import StrideTask, _chunks, run_batch
from mjmtu.errors import InputError
from mjmtu.mtu import MuscleTendonParameters


@pytest.fixture(scope="module")
def tasks():
    return [StrideTask(exo_stiffness=k) for k in (0.0, 80.0, 160.0)] + [
        StrideTask(muscle=MuscleTendonParameters.from_morphology(l, 320e3)) for l in (0.362, 0.368)
    ]


def test_parallel_batch_equals_serial_bit_for_bit(model, stride, tasks):
    serial = run_batch(model, stride, tasks, executor=None)
    with cf.ProcessPoolExecutor(max_workers=2) as ex:
        parallel = run_batch(model, stride, tasks, executor=ex, chunks_per_worker=1)
    assert len(parallel) == len(tasks)
    for a, b in zip(serial, parallel):
        names, va = a.table()
        assert np.array_equal(va, b.table()[1])
    # the tasks really differ: exo moment grows with k, force changes with the morphology
    assert serial[0].moment_exo_nm.max() == 0 < serial[1].moment_exo_nm.max() < serial[2].moment_exo_nm.max()
    assert not np.array_equal(serial[3].force_n, serial[4].force_n)


class _ClusterLikeExecutor(cf.Executor):
    """A stand-in for a cluster's executor (Dask's ``Client.get_executor()``, Ray's): a plain
    ``concurrent.futures.Executor`` that is not a process pool and has no ``_max_workers``."""

    def __init__(self) -> None:
        self._inner = cf.ProcessPoolExecutor(max_workers=2)
        self.submitted = 0

    def submit(self, fn, /, *args, **kwargs):
        self.submitted += 1
        return self._inner.submit(fn, *args, **kwargs)

    def shutdown(self, wait=True, **kwargs):
        self._inner.shutdown(wait=wait)


def test_any_executor_gives_the_serial_result(model, stride, tasks):
    serial = run_batch(model, stride, tasks, executor=None)
    with _ClusterLikeExecutor() as ex:
        other = run_batch(model, stride, tasks, executor=ex)
        assert ex.submitted > 1  # the batch really went out in pieces
    for a, b in zip(serial, other):
        assert np.array_equal(a.table()[1], b.table()[1])


def test_thread_pools_are_refused(model, stride, tasks):
    with cf.ThreadPoolExecutor(2) as ex, pytest.raises(InputError, match="process-based"):
        run_batch(model, stride, tasks, executor=ex)


def test_chunks_cover_every_task_in_order():
    items = list(range(11))
    for n in (1, 2, 3, 4, 11, 20):
        pieces = _chunks(items, n)
        assert [x for p in pieces for x in p] == items
        assert all(len(p) > 0 for p in pieces)
