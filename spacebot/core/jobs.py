"""Independent jobs on a `concurrent.futures` executor, results in job order.

The one meaning of ``executor`` everywhere in spacebot (sizing sweeps, and any
other batch of independent jobs):

* ``executor=None`` runs the jobs here, in this process, one after another.
* Any `concurrent.futures.Executor` runs them there: `MakeProcessPool` (a
  pool of processes), a ``ThreadPoolExecutor``, or a Dask client's
  ``client.get_executor()``.  The caller owns the executor it passes and
  shuts it down; `RunJobs` never does.

Results come back in job order whatever order the jobs finish in, so they do
not depend on the executor.  Jobs sent to other processes must pickle: carry
NumPy data, not Drake objects.
"""

from __future__ import annotations

import concurrent.futures
import logging
import multiprocessing
from typing import Callable, Optional, Sequence

_logger = logging.getLogger(__name__)

Progress = Callable[[int, int], None]
"""progress(done, total), called after each job."""


def MakeProcessPool(
    max_workers: Optional[int] = None,
) -> concurrent.futures.ProcessPoolExecutor:
    """A pool of max_workers processes (None: one per CPU).

    max_workers: the number of worker processes; they start when jobs are
    submitted, not before.  Use it as a context manager (``with
    MakeProcessPool() as pool:``) or shut it down when done.
    """
    # "spawn": the workers start clean instead of forking a process that holds
    # Drake's and the solvers' threads.
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=max_workers, mp_context=multiprocessing.get_context("spawn")
    )


def RunJobs(
    function: Callable,
    jobs: Sequence[tuple],
    executor: Optional[concurrent.futures.Executor] = None,
    progress: Optional[Progress] = None,
    what: str = "jobs",
) -> list:
    """[function(*job) for job in jobs], in job order.

    function: what each job runs (picklable for a process pool: a module-level
    function).  jobs: the argument tuples, one a job.  executor: None runs
    them here, in turn; else any `concurrent.futures.Executor` (see the
    module text).  progress: called as progress(done, total) after each job.
    what: the name of the batch in log messages.
    """
    jobs = list(jobs)
    results = [None] * len(jobs)

    def report(done):
        if progress is not None:
            progress(done, len(jobs))
        _logger.info("%s: %d of %d done", what, done, len(jobs))

    if executor is None:
        for done, (i, job) in enumerate(enumerate(jobs), 1):
            results[i] = function(*job)
            report(done)
        return results
    futures = {executor.submit(function, *job): i for i, job in enumerate(jobs)}
    try:
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            results[futures[future]] = future.result()
            report(done)
    finally:
        for future in futures:  # a failed job: do not leave the others queued
            future.cancel()
    return results


__all__ = ["MakeProcessPool", "Progress", "RunJobs"]
