"""Exact collision checking with Pinocchio + Coal: robot self collision, attached objects,
obstacles.

One ``pin.GeometryModel`` holds the robot's collision meshes (``RobotModel.geometry``), the
objects the robot carries (``AttachedObject``: the dual arm's tray, the single arm's cylinder)
and the obstacles (axis-aligned boxes and an occupancy grid, fixed to the universe joint). Only
the pairs that can matter are registered:

- robot vs robot: the pairs already in ``RobotModel.geometry`` (same-link and SRDF pairs removed);
- attached object vs robot, except the links in ``AttachedObject.touching_links``;
- robot and attached objects vs every obstacle (never obstacle vs obstacle, never attached vs
  attached: those are rigid with each other).

Every query runs a Pinocchio broad-phase manager (Coal's ``SSaPCollisionManager``): it compares
world AABBs first and runs the exact narrow phase (mesh BVH, boxes, octree) only on overlapping
active pairs, stopping at the first collision, which costs a fraction of Pinocchio's loop over
all pairs (``python -m lpo_planner.bench.collision_speed`` times both). The broad phase agreed
with the exhaustive loop on all of 2,000 configurations per scene (the tests repeat that
check); Coal's ``SaP`` and ``DynamicAABBTreeArray`` managers did not and are not used.

Occupancy grids become obstacles in one of two exact ways (both cover exactly the occupied
cells):

- merged boxes (``occupancy_boxes``: a greedy merge of occupied cells into disjoint boxes, first
  along x, then y, then z). A voxelised box scene collapses to about one box per obstacle (the
  dual-arm scene: 5 boxes);
- one Coal ``OcTree`` whose leaves are the occupied cells (its cost barely grows with the cell
  count).

The broad phase pays per box (an x-run merge alone of the voxelised dual-arm scene gives
almost two hundred), so the checker uses merged boxes while they number at most
``max_grid_boxes`` (default 48, below where the octree becomes cheaper) and the octree beyond
(noisy sensor grids).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from lpo_planner.kinematics.constraints import tray_placement, tray_size_m
from lpo_planner.kinematics.robot import RobotModel
from lpo_planner.world.geometry import Box, GridSpec

LIMIT_TOLERANCE_RAD = 1e-9
"""Slack on the joint limits in ``is_valid``, radians (as ``RobotModel.within_limits``)."""

MAX_GRID_BOXES = 48
"""Largest number of merged boxes an occupancy grid is represented by before the checker falls
back to one octree (below the box count where the octree is cheaper; module docstring)."""

HELD_CYLINDER_RADIUS_M = 0.03
HELD_CYLINDER_LENGTH_M = 0.1
"""The single-arm scenario's held cylinder: length 0.1 m, radius 0.03 m."""


@dataclass(frozen=True)
class BoxShape:
    """A box centred on its object frame.

    Attributes:
        size_m: Full edge lengths along the object's local x, y, z, metres, shape (3,).
    """

    size_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        size = tuple(float(v) for v in np.asarray(self.size_m, dtype=float).reshape(-1))
        if len(size) != 3 or not all(np.isfinite(v) and v > 0.0 for v in size):
            raise ValueError(f"BoxShape size_m must be 3 positive numbers, got {self.size_m!r}")
        object.__setattr__(self, "size_m", size)

    def coal_geometry(self) -> coal.CollisionGeometry:
        """The Coal shape (``coal.Box``)."""
        return coal.Box(*self.size_m)


@dataclass(frozen=True)
class CylinderShape:
    """A solid cylinder centred on its object frame, axis along the object's local z.

    Attributes:
        radius_m: Radius, metres.
        length_m: Full length along z, metres.
    """

    radius_m: float
    length_m: float

    def __post_init__(self) -> None:
        for name in ("radius_m", "length_m"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(
                    f"CylinderShape {name} must be a positive number, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, value)

    def coal_geometry(self) -> coal.CollisionGeometry:
        """The Coal shape (``coal.Cylinder``, axis z)."""
        return coal.Cylinder(self.radius_m, self.length_m)


@dataclass(frozen=True)
class AttachedObject:
    """An object rigidly held by the robot, checked against the robot and the obstacles.

    Attributes:
        name: Unique name (it names the object in ``CollisionChecker.colliding_pairs``).
        frame: Robot frame the object is fixed to, e.g. ``"left_panda_hand_tcp"``.
        placement: Object pose in ``frame`` (``pin.SE3``; the shape is centred on it).
        shape: ``BoxShape`` or ``CylinderShape``.
        touching_links: Robot links the object may touch (the hands and fingers that grasp
            it); pairs with their geometry are not checked.
    """

    name: str
    frame: str
    placement: pin.SE3
    shape: BoxShape | CylinderShape
    touching_links: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.placement, pin.SE3):
            raise ValueError(f"AttachedObject {self.name!r}: placement must be a pin.SE3")
        if not isinstance(self.shape, (BoxShape, CylinderShape)):
            raise ValueError(
                f"AttachedObject {self.name!r}: shape must be a BoxShape or CylinderShape"
            )
        object.__setattr__(self, "touching_links", tuple(self.touching_links))


def grasp_links(robot: RobotModel, frame: str | None = None) -> tuple[str, ...]:
    """The links a grasped object touches (``RobotModel.grasp_links``): those of the arm whose
    TCP frame is ``frame``, or of every arm (``frame`` None or not a TCP frame)."""
    if frame in robot.ee_frames:
        return robot.grasp_links[robot.ee_frames.index(frame)]
    return tuple(link for arm in robot.grasp_links for link in arm)


_CYLINDER_AXIS = {
    # Rotations taking the cylinder's local z onto the named axis of the frame it is held in.
    "x": np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]),  # Ry(pi/2)
    "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # Rx(-pi/2)
    "z": np.eye(3),
}


def held_cylinder(
    robot: RobotModel,
    radius_m: float = HELD_CYLINDER_RADIUS_M,
    length_m: float = HELD_CYLINDER_LENGTH_M,
    offset_m: float = 0.0,
    frame: str | None = None,
    axis: str = "x",
) -> AttachedObject:
    """A held cylinder (a cup grasped from the side): its axis along ``axis`` of ``frame``
    (default: the first TCP's x, the axis ``OrientationConstraint`` keeps vertical by default, so
    the cup stays upright); centred ``offset_m`` along the frame's z (the approach direction),
    touching the grasping arm's ``grasp_links``.

    The reference code does not publish the grasp; with the Panda's defaults, the cylinder sits
    between the fingers (2 mm clearance to each) and reaches 5 cm above and below the TCP.
    """
    frame = frame or robot.ee_frames[0]
    if axis not in _CYLINDER_AXIS:
        raise ValueError(f"cylinder axis must be one of x, y, z, got {axis!r}")
    return AttachedObject(
        name="held_cylinder",
        frame=frame,
        placement=pin.SE3(_CYLINDER_AXIS[axis].copy(), np.array([0.0, 0.0, offset_m])),
        shape=CylinderShape(radius_m, length_m),
        touching_links=grasp_links(robot, frame),
    )


def tray(robot: RobotModel, c: np.ndarray, frame: str | None = None) -> AttachedObject:
    """The closed chain's tray for condition ``c = (d1, d2, th)`` (paper section V-A): a
    0.75 d1 x d1 x 0.01 m box on ``frame`` (default: the first TCP) at
    ``constraints.tray_placement(c)``, touching every arm's grasp links."""
    c = np.asarray(c, dtype=float)
    return AttachedObject(
        name="tray",
        frame=frame or robot.ee_frames[0],
        placement=tray_placement(c),
        shape=BoxShape(tuple(tray_size_m(c))),
        touching_links=grasp_links(robot),
    )


def occupancy_boxes(
    occupancy: np.ndarray, grid: GridSpec, stop_after: int | None = None
) -> list[Box]:
    """Disjoint boxes whose union is exactly the occupied cells of a grid.

    Greedy merge: take the first occupied cell not yet covered (in ``[ix, iy, iz]`` order), grow
    a run along x while cells are occupied and uncovered, grow that run into a rectangle along y
    while the whole next row is, then into a block along z while the whole next rectangle is;
    mark the block covered. A voxelised box scene gives about one box per obstacle; the worst
    case (isolated cells) is one box per cell.

    Args:
        occupancy: Occupied cells, bool, shape ``grid.shape``, indexed ``[ix, iy, iz]``.
        grid: Grid layout.
        stop_after: Return as soon as this many boxes are made (the cover is then partial: for
            callers that fall back to another representation beyond a count).

    Returns:
        Boxes in world coordinates, metres.
    """
    left = _check_occupancy(occupancy, grid).copy()
    nx, ny, nz = left.shape
    res = grid.resolution_m
    boxes: list[Box] = []
    for i, j, k in np.argwhere(left):
        if not left[i, j, k]:
            continue
        i2 = i + 1
        while i2 < nx and left[i2, j, k]:
            i2 += 1
        j2 = j + 1
        while j2 < ny and left[i:i2, j2, k].all():
            j2 += 1
        k2 = k + 1
        while k2 < nz and left[i:i2, j:j2, k2].all():
            k2 += 1
        left[i:i2, j:j2, k:k2] = False
        lo, hi = np.array([i, j, k]), np.array([i2, j2, k2])
        boxes.append(Box(grid.origin_m + 0.5 * (lo + hi) * res, (hi - lo) * res))
        if stop_after is not None and len(boxes) >= stop_after:
            break
    return boxes


def occupancy_octree(occupancy: np.ndarray, grid: GridSpec) -> tuple[coal.OcTree, pin.SE3]:
    """A Coal octree whose leaves are exactly the occupied cells, and its world placement.

    Octomap cells are aligned to multiples of the resolution in the octree's own frame, so the
    tree is built in the grid's frame (cell ``i`` spans ``[i r, (i + 1) r]``, one point at each
    occupied cell centre) and placed at ``grid.origin_m``: the leaves match the cells for any
    origin.

    Returns:
        ``(octree, placement)``; ``occupancy`` must hold at least one occupied cell.
    """
    occ = _check_occupancy(occupancy, grid)
    points = (np.argwhere(occ) + 0.5) * grid.resolution_m
    if len(points) == 0:
        raise ValueError("occupancy_octree: the grid has no occupied cell")
    octree = coal.makeOctree(points.astype(float), grid.resolution_m)
    octree.computeLocalAABB()  # a tight AABB keeps the broad phase useful
    return octree, pin.SE3(np.eye(3), np.array(grid.origin_m, dtype=float))


@dataclass(frozen=True, eq=False)
class MapGeometry:
    """An occupancy grid as Coal obstacles, built once per map and shared by every checker.

    Building the representation (merged boxes, or one octree of the occupied cells) is the
    costly part of a checker for a large map; ``CollisionChecker(..., map_geometry=...)`` adds
    these objects (the Coal geometries are shared, not copied), so a checker per condition or per
    planner costs only the robot's own model.

    Attributes:
        objects: ``(name, Coal geometry, world placement)`` per obstacle (none for an empty map).
        representation: ``"none"``, ``"<n> merged boxes"`` or ``"octree"``.
        occupied_cells: occupied cells of the map.
    """

    objects: tuple[tuple[str, coal.CollisionGeometry, pin.SE3], ...]
    representation: str
    occupied_cells: int

    @classmethod
    def from_occupancy(
        cls, occupancy: np.ndarray, grid: GridSpec, max_grid_boxes: int = MAX_GRID_BOXES
    ) -> MapGeometry:
        """Merged boxes while the grid merges into at most ``max_grid_boxes``, else one octree
        (module docstring); both cover exactly the occupied cells of ``occupancy`` (bool,
        shape ``grid.shape``)."""
        occ = _check_occupancy(occupancy, grid)
        count = int(np.count_nonzero(occ))
        if count == 0:
            return cls((), "none", 0)
        merged = occupancy_boxes(occ, grid, stop_after=int(max_grid_boxes) + 1)
        if len(merged) <= max_grid_boxes:
            objects = tuple(
                (
                    f"grid_box_{k}",
                    coal.Box(*b.size_m),
                    pin.SE3(np.eye(3), np.array(b.center_m, dtype=float)),
                )
                for k, b in enumerate(merged)
            )
            return cls(objects, f"{len(merged)} merged boxes", count)
        octree, placement = occupancy_octree(occ, grid)
        return cls((("occupancy_grid", octree, placement),), "octree", count)


def _check_occupancy(occupancy: np.ndarray, grid: GridSpec | None) -> np.ndarray:
    if not isinstance(grid, GridSpec):
        raise ValueError("an occupancy grid needs its GridSpec (grid=...)")
    occ = np.asarray(occupancy)
    if occ.shape != grid.shape:
        raise ValueError(f"occupancy must have the grid's shape {grid.shape}, got {occ.shape}")
    return occ.astype(bool, copy=False)


class CollisionChecker:
    """Exact validity of configurations: joint limits, self collision, attached objects, obstacles.

    Args:
        robot: The robot (its ``geometry`` holds the collision meshes and self pairs).
        attached: Objects the robot holds (their frames must exist in ``robot.model``).
        boxes: Axis-aligned box obstacles, world frame.
        occupancy: Occupied cells, bool, shape ``grid.shape`` (optional).
        grid: Layout of ``occupancy``; required with it.
        max_grid_boxes: The occupancy grid is checked as merged boxes when it merges into at most
            this many, else as one octree (0: always the octree). See the module docstring.
        map_geometry: A map already turned into obstacles (``MapGeometry``), instead of
            ``occupancy`` and ``grid``.

    Attributes:
        boxes, fixtures, occupancy, grid: The current obstacles (as last given to
            ``set_environment``).
        grid_representation: ``"none"``, ``"<n> merged boxes"`` or ``"octree"``.

    The checker owns its Pinocchio ``Data``; ``robot.data`` is left untouched. Not thread-safe.
    """

    def __init__(
        self,
        robot: RobotModel,
        attached: Sequence[AttachedObject] = (),
        boxes: Sequence[Box] = (),
        occupancy: np.ndarray | None = None,
        grid: GridSpec | None = None,
        *,
        max_grid_boxes: int = MAX_GRID_BOXES,
        map_geometry: MapGeometry | None = None,
        fixtures: Sequence[Box] = (),
    ) -> None:
        self.robot = robot
        self.max_grid_boxes = int(max_grid_boxes)
        self._data = robot.model.createData()
        self._q_shape = (robot.nq,)
        self._lower = robot.lower_rad - LIMIT_TOLERANCE_RAD
        self._upper = robot.upper_rad + LIMIT_TOLERANCE_RAD
        self._attached = tuple(attached)
        names = [a.name for a in self._attached]
        if len(set(names)) != len(names):
            raise ValueError(f"attached object names must be unique, got {names}")
        link_names = {f.name for f in robot.model.frames if f.type == pin.FrameType.BODY}
        for obj in self._attached:
            if not isinstance(obj, AttachedObject):
                raise ValueError(f"attached must hold AttachedObject, got {type(obj).__name__}")
            if not robot.model.existFrame(obj.frame):
                raise ValueError(
                    f"attached object {obj.name!r}: frame {obj.frame!r} is not in {robot.name}"
                )
            unknown = sorted(set(obj.touching_links) - link_names)
            if unknown:
                raise ValueError(
                    f"attached object {obj.name!r}: touching_links not in {robot.name}: {unknown}"
                )
        self.set_environment(boxes, occupancy, grid, map_geometry, fixtures)

    # ----------------------------------------------------------------------------------- setup
    def set_environment(
        self,
        boxes: Sequence[Box] = (),
        occupancy: np.ndarray | None = None,
        grid: GridSpec | None = None,
        map_geometry: MapGeometry | None = None,
        fixtures: Sequence[Box] = (),
    ) -> None:
        """Replace every obstacle (boxes, fixtures and occupancy grid) and rebuild the collision
        model.

        Args:
            boxes: Axis-aligned box obstacles, world frame.
            occupancy: Occupied cells, bool, shape ``grid.shape`` (optional).
            grid: Layout of ``occupancy``; required with it.
            map_geometry: The grid already built (``MapGeometry``), instead of ``occupancy``.
            fixtures: The scenario's own fixed objects (shelf, tables) when they are checked
                too, world frame; named ``fixture_<k>`` in ``colliding_pairs`` so that they are
                told apart from the map's obstacles (``box_<k>``).
        """
        boxes, fixtures = tuple(boxes), tuple(fixtures)
        for label, group in (("boxes", boxes), ("fixtures", fixtures)):
            for k, box in enumerate(group):
                if not isinstance(box, Box):
                    raise ValueError(
                        f"{label}[{k}] is a {type(box).__name__}, not a "
                        "lpo_planner.world.geometry.Box"
                    )
        if map_geometry is not None and occupancy is not None:
            raise ValueError("give either occupancy (with grid) or map_geometry, not both")
        obstacles: list[tuple[str, coal.CollisionGeometry, pin.SE3]] = [
            (
                f"box_{k}",
                coal.Box(*box.size_m),
                pin.SE3(np.eye(3), np.array(box.center_m, dtype=float)),
            )
            for k, box in enumerate(boxes)
        ] + [
            (
                f"fixture_{k}",
                coal.Box(*box.size_m),
                pin.SE3(np.eye(3), np.array(box.center_m, dtype=float)),
            )
            for k, box in enumerate(fixtures)
        ]
        if occupancy is not None:
            map_geometry = MapGeometry.from_occupancy(occupancy, grid, self.max_grid_boxes)
        if map_geometry is not None:
            obstacles += list(map_geometry.objects)
        self.grid_representation = (
            map_geometry.representation if map_geometry is not None else "none"
        )
        self.map_geometry = map_geometry
        self.boxes = boxes
        self.fixtures = fixtures
        self.occupancy = None if occupancy is None else np.array(occupancy, dtype=bool)
        self.grid = grid if occupancy is not None else None
        self._build(obstacles)

    def _build(self, obstacles: list[tuple[str, coal.CollisionGeometry, pin.SE3]]) -> None:
        # Managers point into the geometry model and data: drop them before those.
        self._managers = {}
        self._manager_all = None
        self._exhaustive_data = None
        model = self.robot.model
        gm = self.robot.geometry.copy()
        n_robot = gm.ngeoms
        link_of = [model.frames[g.parentFrame].name for g in gm.geometryObjects]
        attached_ids = []
        for obj in self._attached:
            fid = model.getFrameId(obj.frame)
            frame = model.frames[fid]
            # GeometryObject placements are relative to the parent joint.
            go = pin.GeometryObject(
                obj.name,
                frame.parentJoint,
                fid,
                frame.placement * obj.placement,
                obj.shape.coal_geometry(),
            )
            attached_ids.append(gm.addGeometryObject(go))
        for obj, a in zip(self._attached, attached_ids):
            touching = set(obj.touching_links)
            for i in range(n_robot):
                if link_of[i] not in touching:
                    gm.addCollisionPair(pin.CollisionPair(i, a))
        n_self = len(gm.collisionPairs)  # pairs [0, n_self) are robot/attached self pairs

        for name, geometry, placement in obstacles:
            o = gm.addGeometryObject(pin.GeometryObject(name, 0, 0, placement, geometry))
            for i in list(range(n_robot)) + attached_ids:
                gm.addCollisionPair(pin.CollisionPair(i, o))

        self._gm = gm
        self._n_self_pairs = n_self
        self._manager_all = self._manager(
            "all"
        )  # the others are built on first use (about 1 ms each)

    def _manager(self, kind: str):
        """The broad-phase manager of a query kind, its GeometryData's active pairs restricted:
        "all", "self" (pairs [0, n_self)) or "environment" (the rest)."""
        entry = self._managers.get(kind)
        if entry is None:
            n_pairs = len(self._gm.collisionPairs)
            switched_off = {
                "all": range(0),
                "self": range(self._n_self_pairs, n_pairs),
                "environment": range(self._n_self_pairs),
            }[kind]
            gd = self._gm.createData()
            for k in switched_off:
                gd.deactivateCollisionPair(k)
            entry = (
                pin.BroadPhaseManager_SSaPCollisionManager(self.robot.model, self._gm, gd),
                gd,
            )
            self._managers[kind] = entry
        return entry[0]

    # ------------------------------------------------------------------------------- queries
    @property
    def attached(self) -> tuple[AttachedObject, ...]:
        """The attached objects."""
        return self._attached

    @property
    def geometry_model(self) -> pin.GeometryModel:
        """The combined collision model (robot, attached objects, obstacles); read it only."""
        return self._gm

    @property
    def n_pairs(self) -> int:
        """Number of registered collision pairs."""
        return len(self._gm.collisionPairs)

    def _collides(self, kind: str, q: np.ndarray) -> bool:
        return bool(
            pin.computeCollisions(self.robot.model, self._data, self._manager(kind), q, True)
        )

    def is_valid(self, q: np.ndarray) -> bool:
        """Whether ``q`` (shape (nq,), radians) is inside the joint limits and collision free
        (self, attached objects, obstacles). Raises ValueError on a wrong shape or NaN.

        The hot path of every planner: validation is folded into the limit test (NaN fails
        every comparison) to keep the Python overhead to about 2 us.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != self._q_shape:
            self.robot.check_configuration(q)  # raises, naming the shape
        if not ((q >= self._lower) & (q <= self._upper)).all():
            self.robot.check_configuration(q)  # raises on NaN / inf
            return False
        return not pin.computeCollisions(self.robot.model, self._data, self._manager_all, q, True)

    def in_collision(self, q: np.ndarray) -> bool:
        """Whether ``q`` collides with anything (limits not checked)."""
        return self._collides("all", self.robot.check_configuration(q))

    def in_self_collision(self, q: np.ndarray) -> bool:
        """Whether the robot hits itself or an attached object hits the robot (no obstacles)."""
        return self._collides("self", self.robot.check_configuration(q))

    def in_collision_with_environment(self, q: np.ndarray) -> bool:
        """Whether the robot or an attached object hits an obstacle (boxes, occupancy grid)."""
        return self._collides("environment", self.robot.check_configuration(q))

    def valid_mask(self, qs: np.ndarray) -> np.ndarray:
        """``is_valid`` of each row of ``qs`` (shape (n, nq)), bool array of shape (n,)."""
        qs = np.asarray(qs, dtype=float)
        if qs.ndim != 2 or qs.shape[1] != self.robot.nq:
            raise ValueError(f"qs must have shape (n, {self.robot.nq}), got {qs.shape}")
        if not np.all(np.isfinite(qs)):
            raise ValueError("qs contains NaN or infinite values")
        inside = np.all((qs >= self._lower) & (qs <= self._upper), axis=1)
        return np.array(
            [ok and not self._collides("all", q) for ok, q in zip(inside, qs)], dtype=bool
        )

    def colliding_pairs(self, q: np.ndarray) -> list[tuple[str, str]]:
        """Every colliding pair at ``q`` by geometry name (robot geometries are named
        ``<link>_<k>``, obstacles ``box_<k>``, ``fixture_<k>``, ``grid_box_<k>`` or
        ``occupancy_grid``).

        Exhaustive over all pairs (no broad phase, no early stop): for messages and debugging.
        """
        q = self.robot.check_configuration(q)
        if self._exhaustive_data is None:
            self._exhaustive_data = self._gm.createData()
        gd = self._exhaustive_data
        pin.computeCollisions(self.robot.model, self._data, self._gm, gd, q, False)
        objs = self._gm.geometryObjects
        return [
            (objs[p.first].name, objs[p.second].name)
            for k, p in enumerate(self._gm.collisionPairs)
            if gd.collisionResults[k].isCollision()
        ]
