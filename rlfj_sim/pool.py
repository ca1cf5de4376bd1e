"""Worker processes that stop cleanly, for the offline tools that spread plants over cores.

Two ways a ``with multiprocessing.Pool()`` block can hang at its end, both seen here:

* its ``terminate()`` kills workers with SIGTERM, and one killed while it holds the task
  queue's lock leaves the others waiting on that lock forever (rlfj_sim.batch);
* a worker forked from a process whose SIGTERM handler does not exit (rclpy's, installed by
  ``rclpy.init`` with its default signal handling, e.g. in a test process) survives SIGTERM,
  and ``terminate()`` then joins it forever (check_issue3's bounds after test_nodes.py).

And one way a job can hang the map: a worker passes back only an ``Exception``. A job that
raises SystemExit (startup_plan's ``Problem`` refusing a config) ends its worker, and its
result never comes.

:func:`default_signals` is the workers' initializer: SIGTERM and SIGINT get their default
actions back. :func:`ordered_map` closes the pool once the last result is in, so the workers
exit on their own; only an error in a job terminates them. A job's SystemExit is raised
again in the caller.
"""
from __future__ import annotations

import signal
from typing import Callable, Iterable, Iterator


def default_signals(*then) -> None:
    """Pool initializer: SIGTERM and SIGINT back to their default actions; then ``then[0]
    (*then[1:])`` if given (a further initializer and its arguments)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    if then:
        then[0](*then[1:])


class _Job:
    """``fn`` in a worker: (True, result), or (False, code) where it raised SystemExit."""

    def __init__(self, fn: Callable) -> None:
        self.fn = fn

    def __call__(self, item):
        try:
            return True, self.fn(item)
        except SystemExit as exc:
            return False, exc.code


def ordered_map(fn: Callable, items: Iterable, workers: int = 1) -> Iterator:
    """``fn(item)`` of every item, in order, each as soon as it is known (a generator), over
    ``workers`` processes (``fn`` must pickle: a module-level function, or a functools.partial
    of one); in this process when ``workers`` <= 1. An error of a job, or its SystemExit, is
    raised here."""
    items = list(items)
    if workers <= 1:
        yield from map(fn, items)
        return
    from multiprocessing import Pool
    pool = Pool(workers, initializer=default_signals)
    try:
        for done, value in pool.imap(_Job(fn), items):
            if not done:
                raise SystemExit(value)
            yield value
        pool.close()            # the workers exit on their own after the last job
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
