"""Collision maps as the planner receives them: validated, resampled for the networks, with the SDF.

A map is an occupancy grid in the world frame (any origin, resolution and size; a sensor map is
usually finer than the networks' 32^3 grid). ``build_snapshot`` turns one into an immutable
``MapSnapshot``:

- the map itself, used for the exact Coal checks (``Planner.set_collision_map``), so a fine map
  gives tight exact checks;
- per scenario, the map resampled onto the scenario's model grid (``resample_occupancy``: a
  model cell is occupied when it overlaps an occupied map cell by a positive volume, so a map on
  a subdivision of the model grid gives exactly the overlap voxelisation the networks were
  trained on) and its signed distance field (``SignedDistanceField.from_occupancy``).

Map cells outside a scenario's model grid still count for the exact checks; the networks see
only what lies inside their grid.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .geometry import GridSpec
from .scenarios import Scenario
from .sdf import SignedDistanceField

OVERLAP_EPSILON = 1e-6
"""Overlaps thinner than this fraction of a model cell do not occupy it (rounding of aligned
grids)."""


def resample_occupancy(occupancy: np.ndarray, source: GridSpec, target: GridSpec) -> np.ndarray:
    """The cells of ``target`` that overlap an occupied cell of ``source`` (by a positive volume).

    Args:
        occupancy: bool, shape ``source.shape``, indexed ``[x, y, z]``.
        source: layout of ``occupancy`` (world frame, metres).
        target: the grid to fill (world frame, metres).

    Returns:
        bool array of shape ``target.shape``. Identical grids give a copy of ``occupancy``.
        Cost: one vectorised pass per offset inside the widest source cell's footprint
        (about 20 ms for 10^5 occupied cells here).
    """
    occupancy = np.asarray(occupancy, dtype=bool)
    if occupancy.shape != source.shape:
        raise ValueError(f"occupancy of shape {occupancy.shape} does not match its grid {source.shape}")
    if (source.shape == target.shape and source.resolution_m == target.resolution_m
            and np.array_equal(source.origin_m, target.origin_m)):
        return occupancy.copy()
    out = np.zeros(target.shape, dtype=bool)
    cells = np.argwhere(occupancy)
    if len(cells) == 0:
        return out
    lo_m = source.origin_m + cells * source.resolution_m
    lo_f = (lo_m - target.origin_m) / target.resolution_m
    hi_f = lo_f + source.resolution_m / target.resolution_m
    lo = np.floor(lo_f + OVERLAP_EPSILON).astype(np.int64)
    hi = np.ceil(hi_f - OVERLAP_EPSILON).astype(np.int64) - 1  # inclusive
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, target.shape_array - 1)
    inside = np.all(lo <= hi, axis=1)
    lo, hi = lo[inside], hi[inside]
    if len(lo) == 0:
        return out
    span = int((hi - lo).max()) + 1
    for dx in range(span):
        for dy in range(span):
            for dz in range(span):
                idx = lo + np.array([dx, dy, dz])
                keep = np.all(idx <= hi, axis=1)
                if keep.any():
                    k = idx[keep]
                    out[k[:, 0], k[:, 1], k[:, 2]] = True
    return out


@dataclass(frozen=True, eq=False)
class ScenarioView:
    """A map as one scenario's networks see it.

    Attributes:
        occupancy: bool, shape ``scenario.grid.shape`` (32^3), the map resampled.
        sdf: its signed distance field, metres.
    """

    occupancy: np.ndarray
    sdf: SignedDistanceField
    features: tuple | None = None
    """The networks' encodings of ``occupancy`` and ``sdf`` (voxel z_V, SDF z_S), when a
    service has computed them (``PlanningService.encode_snapshot``)."""


@dataclass(frozen=True, eq=False)
class MapSnapshot:
    """One received map, ready for planning; never modified after it is built.

    Attributes:
        sequence: 1 for the first map, then counting up.
        frame_id: the map's frame (the trajectories' header.frame_id).
        stamp_s: the map's own time stamp (header.stamp), seconds.
        received_monotonic_s: ``time.monotonic()`` when it arrived (for the staleness limit).
        occupancy: bool, shape ``grid.shape``, read-only: the map for exact checks.
        grid: its layout.
        views: per scenario name, the resampled occupancy and SDF.
        build_time_s: time from the validated array to this snapshot (resampling + SDF), s.
    """

    sequence: int
    frame_id: str
    stamp_s: float
    received_monotonic_s: float
    occupancy: np.ndarray
    grid: GridSpec
    views: Mapping[str, ScenarioView] = field(default_factory=dict)
    build_time_s: float = 0.0

    @property
    def occupied_cells(self) -> int:
        return int(self.occupancy.sum())

    def age_s(self, now_monotonic_s: float | None = None) -> float:
        """Seconds since the map arrived."""
        now = time.monotonic() if now_monotonic_s is None else now_monotonic_s
        return now - self.received_monotonic_s


def build_snapshot(occupancy: np.ndarray, grid: GridSpec, scenarios: Sequence[Scenario], sequence: int = 1,
                   frame_id: str = "world", stamp_s: float = 0.0,
                   received_monotonic_s: float | None = None) -> MapSnapshot:
    """Resample a map onto every scenario's model grid and compute each SDF.

    Args:
        occupancy: bool, shape ``grid.shape``.
        grid: the map's layout (world frame).
        scenarios: the scenarios the snapshot serves.
        sequence, frame_id, stamp_s, received_monotonic_s: bookkeeping (see ``MapSnapshot``).
    """
    t0 = time.perf_counter()
    received = time.monotonic() if received_monotonic_s is None else received_monotonic_s
    occ = np.array(occupancy, dtype=bool)
    if occ.shape != grid.shape:
        raise ValueError(f"occupancy of shape {occ.shape} does not match its grid {grid.shape}")
    occ.setflags(write=False)
    views = {}
    for s in scenarios:
        model = resample_occupancy(occ, grid, s.grid)
        model.setflags(write=False)
        views[s.name] = ScenarioView(model, SignedDistanceField.from_occupancy(model, s.grid))
    return MapSnapshot(sequence, frame_id, float(stamp_s), received, occ, grid, views,
                       build_time_s=time.perf_counter() - t0)
