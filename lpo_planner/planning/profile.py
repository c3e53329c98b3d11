"""Where a search's time goes: timed stand-ins for the exact checker, the projection and the
networks, filling ``SearchStats``.

Each wrapper adds two ``time.perf_counter`` reads per call (about 0.1 us, against 8-15 us for a
Coal check and 0.1-1 ms for a projection), so the split costs the search about 1 %.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


class TimedChecker:
    """A ``CollisionChecker`` whose ``is_valid`` / ``valid_mask`` calls are timed into
    ``stats.collision_time_s`` and counted in ``stats.collision_checks`` (configurations);
    every other attribute is the wrapped checker's."""

    def __init__(self, checker, stats) -> None:
        self._checker, self._stats = checker, stats

    def is_valid(self, q) -> bool:
        t0 = time.perf_counter()
        try:
            return self._checker.is_valid(q)
        finally:
            self._stats.collision_time_s += time.perf_counter() - t0
            self._stats.collision_checks += 1

    def valid_mask(self, qs):
        t0 = time.perf_counter()
        try:
            return self._checker.valid_mask(qs)
        finally:
            self._stats.collision_time_s += time.perf_counter() - t0
            self._stats.collision_checks += len(qs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._checker, name)


def timed_projection(project: Callable, stats) -> Callable:
    """``project`` with its calls timed into ``stats.projection_time_s`` and counted in
    ``stats.projections``."""

    def timed(q):
        t0 = time.perf_counter()
        try:
            return project(q)
        finally:
            stats.projection_time_s += time.perf_counter() - t0
            stats.projections += 1

    return timed


class TimedNetworks:
    """A bound ``LatentModels`` whose network queries (``valid_probability``, ``decode``,
    ``encode``, ``distance_gradient``) are timed into ``stats.network_time_s`` and counted in
    ``stats.network_queries`` (calls, each a batch)."""

    QUERIES = ("valid_probability", "decode", "encode", "distance_gradient")

    def __init__(self, models, stats) -> None:
        self._models, self._stats = models, stats

    def __getattr__(self, name: str) -> Any:
        target = getattr(self._models, name)
        if name not in self.QUERIES:
            return target

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return target(*args, **kwargs)
            finally:
                self._stats.network_time_s += time.perf_counter() - t0
                self._stats.network_queries += 1

        return timed
