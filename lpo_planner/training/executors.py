"""Where data generation's units of work run: worker processes of this machine, or Ray tasks.

Both executors take an ``initializer(*initargs)`` that every worker runs once before its first
unit (it loads the scenario), and offer ``imap_unordered(fn, jobs)``: the results of ``fn(job)``
in the order they finish. The units draw their random numbers from their own seeds, so which
worker runs a unit, and when, does not change the data.

``ProcessExecutor``
    A ``multiprocessing`` pool (spawn) of ``workers`` processes.
``RayExecutor``
    Ray tasks of one CPU each, on the cluster at ``address`` (``ray start --head`` prints it;
    ``auto``: the cluster this machine belongs to) or, without an address, on a local Ray
    instance of ``workers`` CPUs started for the run and stopped after it. At most
    ``IN_FLIGHT_PER_CPU`` tasks per cluster CPU are submitted at a time, so a long run does not
    hold every unit's arguments and results in Ray's object store at once. The workers import
    ``lpo_planner``: on a cluster it must be installed on every node, with the same version as
    on the driver; results come back to the driver, which writes every file itself.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import socket
from collections.abc import Callable, Iterable, Iterator
from typing import Any

IN_FLIGHT_PER_CPU = 4
"""Ray tasks submitted ahead per cluster CPU."""
LOCAL_OBJECT_STORE_BYTES = 256 * 1024 * 1024
"""Object store of a local Ray instance: the units' results are small (a scene is ~200 kB)."""

_INITIALISED: set[tuple] = set()
"""(initializer, initargs) already run in this (Ray worker) process."""


class ProcessExecutor:
    """A spawn pool of ``workers`` processes, each initialised once."""

    def __init__(self, workers: int, initializer: Callable[..., None], initargs: tuple) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._pool = ctx.Pool(workers, initializer=initializer, initargs=initargs)

    def imap_unordered(self, fn: Callable[[Any], Any], jobs: Iterable) -> Iterator:
        return self._pool.imap_unordered(fn, list(jobs))

    def close(self) -> None:
        self._pool.terminate()
        self._pool.join()

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _run_initialised(initializer: Callable[..., None], initargs: tuple, fn: Callable, job: Any):
    """A Ray task: run the worker's initializer once per process, then ``fn(job)``."""
    key = (initializer.__module__, initializer.__qualname__, initargs)
    if key not in _INITIALISED:
        initializer(*initargs)
        _INITIALISED.add(key)
    return fn(job)


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Refuse a ``host:port`` where nothing listens (Ray itself would retry for minutes).

    Raises:
        ValueError: the address is malformed or nothing answers there within ``timeout_s``.
    """
    target = address.removeprefix("ray://")
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"Ray address {address!r} is not HOST:PORT (or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ValueError(f"no Ray cluster at {address}: {exc}") from exc


class RayExecutor:
    """Ray tasks on the cluster at ``address``, or on a local instance of ``workers`` CPUs.

    Raises:
        ValueError: Ray is not installed, or no cluster answers at ``address``.
    """

    def __init__(
        self,
        address: str | None,
        workers: int,
        initializer: Callable[..., None],
        initargs: tuple,
    ) -> None:
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - ray is a pinned dependency
            raise ValueError("--ray needs the ray package (requirements.txt)") from exc
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        self._ray = ray
        self._owns = not ray.is_initialized()
        if self._owns:
            if address and address != "auto":
                _check_reachable(address)
            try:
                if address:
                    ray.init(address=address, log_to_driver=False)
                else:
                    ray.init(
                        num_cpus=workers,
                        include_dashboard=False,
                        log_to_driver=False,
                        object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                    )
            except (ConnectionError, RuntimeError, ValueError) as exc:
                where = address or "a local instance"
                raise ValueError(f"no Ray cluster at {where}: {exc}") from exc
        self.cpus = max(1, int(ray.cluster_resources().get("CPU", workers)))
        self._task = ray.remote(num_cpus=1)(_run_initialised)
        self._init = (initializer, initargs)

    def imap_unordered(self, fn: Callable[[Any], Any], jobs: Iterable) -> Iterator:
        ray = self._ray
        todo = iter(jobs)

        def submit(n: int) -> list:
            return [self._task.remote(*self._init, fn, job) for job in itertools.islice(todo, n)]

        pending = submit(IN_FLIGHT_PER_CPU * self.cpus)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            pending += submit(1)
            yield ray.get(done[0])

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
