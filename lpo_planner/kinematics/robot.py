"""Robot models built with Pinocchio from a scenario file's robot section.

``load_robot`` turns a ``scenarios.spec.RobotSpec`` into a ``RobotModel``: the URDF with its
locked joints made fixed (at their values), one copy per arm with the arm's prefix on every link
and joint name, each arm's base placed in the world, optionally on a base box; the SRDF's
disabled collision pairs (per arm) removed. The configuration is the arms' planning joints, arm
after arm, in radians. Geometry: the URDF's collision meshes (``RobotModel.geometry``, for Coal)
and the envelope URDF's capsule primitives (``RobotModel.collision_urdf``), from which the sphere
envelope is built (``lpo_planner.world.envelope``).

``load_panda`` and ``load_dual_panda`` are the robots of the shipped Panda scenarios.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from lpo_planner.scenarios.spec import RobotSpec, ScenarioFileError

BASE_BOX_LINK = "base_box"
"""Name of the link of ``RobotSpec.base_box_m`` (at the world origin)."""


def _floats(text: str | None, default: str = "0 0 0") -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _lock_joints(root: ET.Element, locked: dict[str, float]) -> None:
    """Turn the ``locked`` joints into fixed joints at their values (in place): a prismatic
    joint's origin moves by value * axis (m), a revolute one's turns by value about its axis
    (rad)."""
    for joint in root.findall("joint"):
        name = joint.get("name")
        if name not in locked:
            continue
        kind = joint.get("type")
        axis_el = joint.find("axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, "1 0 0")
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        if kind == "prismatic":
            xyz = _floats(origin.get("xyz")) + locked[name] * axis
            origin.set("xyz", " ".join(f"{v:.6g}" for v in xyz))
        elif kind in ("revolute", "continuous"):
            rpy = _floats(origin.get("rpy"))
            turn = pin.AngleAxis(locked[name], axis / np.linalg.norm(axis)).matrix()
            rot = pin.rpy.rpyToMatrix(*rpy) @ turn
            origin.set("rpy", " ".join(f"{v:.9g}" for v in pin.rpy.matrixToRpy(rot)))
        joint.set("type", "fixed")
        for tag in ("axis", "limit", "mimic", "safety_controller", "dynamics", "calibration"):
            for el in joint.findall(tag):
                joint.remove(el)


def _prefix_names(root: ET.Element, prefix: str) -> None:
    """Prefix every link and joint name (and references to them) with ``prefix`` (in place)."""
    for el in root.iter():
        if el.tag in ("link", "joint") and el.get("name"):
            el.set("name", prefix + el.get("name"))
        elif el.tag in ("parent", "child") and el.get("link"):
            el.set("link", prefix + el.get("link"))


def _root_link(root: ET.Element) -> str:
    """The link of a URDF that is no joint's child."""
    children = {j.find("child").get("link") for j in root.findall("joint")}
    roots = [el.get("name") for el in root.findall("link") if el.get("name") not in children]
    return roots[0]


def _srdf_disabled_pairs(srdf: Path | None, prefix: str = "") -> list[tuple[str, str]]:
    if srdf is None:
        return []
    root = ET.parse(srdf).getroot()
    return [
        (prefix + d.get("link1"), prefix + d.get("link2"))
        for d in root.findall("disable_collisions")
    ]


def _xyz(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _parse(path: Path, source: Path, key: str) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ScenarioFileError(source, key, f"{path.name} does not load ({exc})") from None


def robot_urdf(spec: RobotSpec, source: Path, envelope: bool = False) -> str:
    """URDF text of the robot of ``spec`` (``envelope``: from the envelope URDF).

    One arm without a prefix, base offset or base box is the URDF itself (locked joints fixed).
    Otherwise a ``world`` link carries the base box (if any) and each arm in order, its names
    prefixed and its root link placed at the arm's base; the tree order makes Pinocchio order
    the configuration arm after arm.
    """
    path, key = (
        (spec.envelope_urdf, "robot.envelope_urdf") if envelope else (spec.urdf, "robot.urdf")
    )
    locked = dict(spec.locked_joints)
    (only,) = spec.arms if len(spec.arms) == 1 else (None,)
    if (
        only is not None
        and not only.prefix
        and not any(only.base_xyz_m)
        and spec.base_box_m is None
    ):
        root = _parse(path, source, key)
        _lock_joints(root, locked)
        return ET.tostring(root, encoding="unicode")
    robot = ET.Element("robot", name=spec.name)
    ET.SubElement(robot, "link", name="world")
    if spec.base_box_m is not None:
        base = ET.SubElement(robot, "link", name=BASE_BOX_LINK)
        col = ET.SubElement(base, "collision")
        ET.SubElement(col, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(ET.SubElement(col, "geometry"), "box", size=_xyz(spec.base_box_m))
        j = ET.SubElement(robot, "joint", name=f"{BASE_BOX_LINK}_joint", type="fixed")
        ET.SubElement(j, "parent", link="world")
        ET.SubElement(j, "child", link=BASE_BOX_LINK)
        ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
    for arm in spec.arms:
        tree = _parse(path, source, key)
        _lock_joints(tree, locked)
        arm_root = arm.prefix + _root_link(tree)
        _prefix_names(tree, arm.prefix)
        for el in list(tree):
            if el.tag in ("link", "joint"):
                robot.append(el)
        j = ET.SubElement(robot, "joint", name=f"{arm.prefix}mount_joint", type="fixed")
        ET.SubElement(j, "parent", link="world")
        ET.SubElement(j, "child", link=arm_root)
        ET.SubElement(j, "origin", xyz=_xyz(arm.base_xyz_m), rpy="0 0 0")
    return ET.tostring(robot, encoding="unicode")


@dataclass
class RobotModel:
    """A Pinocchio kinematic model with its collision meshes and limits.

    Attributes:
        name: the robot's name (``RobotSpec.name``).
        model: Pinocchio model; ``nq == nv`` (revolute joints only).
        geometry: collision ``GeometryModel`` (meshes), with the SRDF pairs already removed.
        joint_names: configuration order, length ``nq``.
        lower_rad, upper_rad: joint limits, shape (nq,).
        velocity_limit_rad_s: joint velocity limits, shape (nq,).
        acceleration_limit_rad_s2: joint acceleration limits, shape (nq,) (the time
            parameterisation's bounds).
        jerk_limit_rad_s3: joint jerk limits, shape (nq,) (the smoothed trajectory's bounds).
        ee_frames: end-effector (TCP) frame names, one per arm, in arm order.
        urdf: the URDF text the model was built from.
        collision_urdf: the capsule-primitive URDF text (same link names), for the envelope.
        disabled_pairs: link-name pairs excluded from self-collision checks.
        ready_rad: a collision-free rest configuration, shape (nq,).
        grasp_links: per arm, the links a held object may touch.
    """

    name: str
    model: pin.Model
    geometry: pin.GeometryModel
    joint_names: list[str]
    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_limit_rad_s: np.ndarray
    acceleration_limit_rad_s2: np.ndarray
    jerk_limit_rad_s3: np.ndarray
    ee_frames: list[str]
    urdf: str
    collision_urdf: str
    disabled_pairs: list[tuple[str, str]] = field(default_factory=list)
    ready_rad: np.ndarray | None = None
    grasp_links: tuple[tuple[str, ...], ...] = ()

    def __post_init__(self) -> None:
        self.data = self.model.createData()
        self.ee_frame_ids = [self.model.getFrameId(f) for f in self.ee_frames]

    @property
    def nq(self) -> int:
        """Number of configuration variables."""
        return self.model.nq

    def check_configuration(self, q: np.ndarray, what: str = "q") -> np.ndarray:
        """Return ``q`` as a float array of shape (nq,), or raise ValueError naming the problem."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ValueError(f"{what} must have shape ({self.nq},) for {self.name}, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"{what} contains NaN or infinite values: {q}")
        return q

    def within_limits(self, q: np.ndarray, tol_rad: float = 1e-9) -> bool:
        """Whether every joint is inside its limits (with ``tol_rad`` slack)."""
        return bool(
            np.all(q >= self.lower_rad - tol_rad) and np.all(q <= self.upper_rad + tol_rad)
        )

    def random_configurations(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform random configurations inside the joint limits, shape (n, nq)."""
        return rng.uniform(self.lower_rad, self.upper_rad, size=(n, self.nq))

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics and frame placements for ``q`` into ``self.data``."""
        pin.framesForwardKinematics(self.model, self.data, q)

    def frame_pose(self, q: np.ndarray, frame: str) -> pin.SE3:
        """World pose of ``frame`` at ``q`` (a copy)."""
        self.update(q)
        return pin.SE3(self.data.oMf[self.model.getFrameId(frame)])

    def ee_poses(self, q: np.ndarray) -> list[pin.SE3]:
        """World poses of the end-effector frames at ``q``, one per arm (left first)."""
        self.update(q)
        return [pin.SE3(self.data.oMf[i]) for i in self.ee_frame_ids]


def load_robot(spec: RobotSpec, source: Path) -> RobotModel:
    """Build the robot of a scenario file (``source``, named in errors).

    Raises:
        ScenarioFileError: a URDF that does not load, a planning joint, TCP frame or grasp link
            missing from it, a movable joint neither planned nor locked, planning joints out of
            the URDF's order, or a model with joints other than one-variable ones.
    """

    def fail(key: str, reason: str) -> ScenarioFileError:
        return ScenarioFileError(source, key, reason)

    urdf, collision_urdf = robot_urdf(spec, source), robot_urdf(spec, source, envelope=True)
    try:
        model = pin.buildModelFromXML(urdf)
        geometry = pin.buildGeomFromUrdfString(
            model, urdf, pin.GeometryType.COLLISION, None, [str(d) for d in spec.package_dirs]
        )
    except (RuntimeError, ValueError) as exc:
        raise fail("robot.urdf", f"{spec.urdf.name} does not load ({exc})") from None
    joint_names = [model.names[i] for i in range(1, model.njoints)]
    expected = [arm.prefix + j for arm in spec.arms for j in spec.planning_joints]
    missing = [j for j in expected if j not in joint_names]
    if missing:
        raise fail("robot.planning_joints", f"no joint {missing[0]!r} in {spec.urdf.name}")
    extra = [j for j in joint_names if j not in expected]
    if extra:
        raise fail(
            "robot.locked_joints", f"joint {extra[0]!r} is movable but neither planned nor locked"
        )
    if joint_names != expected:
        raise fail("robot.planning_joints", f"must follow the URDF's tree order {joint_names}")
    if model.nq != len(joint_names) or model.nv != len(joint_names):
        raise fail("robot.planning_joints", "only one-variable joints (revolute, prismatic)")
    for i, arm in enumerate(spec.arms):
        if not model.existFrame(arm.prefix + arm.tcp_frame):
            raise fail(f"robot.arms[{i}].tcp_frame", f"no frame {arm.tcp_frame!r} in the URDF")
    body = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    for link in spec.grasp_links:
        if spec.arms[0].prefix + link not in body:
            raise fail("robot.grasp_links", f"no link {link!r} in the URDF")
    disabled = [p for arm in spec.arms for p in _srdf_disabled_pairs(spec.srdf, arm.prefix)]
    if spec.base_box_m is not None:  # each arm's base link stands on the box
        arm_root = _root_link(_parse(spec.urdf, source, "robot.urdf"))
        disabled += [(BASE_BOX_LINK, arm.prefix + arm_root) for arm in spec.arms]
    _remove_pairs(model, geometry, disabled)
    arms = len(spec.arms)
    return RobotModel(
        name=spec.name,
        model=model,
        geometry=geometry,
        joint_names=joint_names,
        lower_rad=model.lowerPositionLimit.copy(),
        upper_rad=model.upperPositionLimit.copy(),
        velocity_limit_rad_s=model.velocityLimit.copy(),
        acceleration_limit_rad_s2=np.tile(spec.acceleration_limits_rad_s2, arms),
        jerk_limit_rad_s3=np.tile(np.asarray(spec.jerk_limits_rad_s3, dtype=float), arms),
        ee_frames=[arm.prefix + arm.tcp_frame for arm in spec.arms],
        urdf=urdf,
        collision_urdf=collision_urdf,
        disabled_pairs=disabled,
        ready_rad=np.tile(spec.ready_rad, arms),
        grasp_links=tuple(
            tuple(
                f.name
                for f in model.frames
                if f.type == pin.FrameType.BODY
                and f.name in {arm.prefix + link for link in spec.grasp_links}
            )
            for arm in spec.arms
        ),
    )


def _remove_pairs(model: pin.Model, geometry: pin.GeometryModel, disabled) -> None:
    """Add every collision pair, then remove those within one link or between disabled links."""
    geometry.addAllCollisionPairs()
    link_of = {g.name: model.frames[g.parentFrame].name for g in geometry.geometryObjects}
    index = {g.name: i for i, g in enumerate(geometry.geometryObjects)}
    skip = {frozenset((a, b)) for a, b in disabled}
    for gname_a, ia in index.items():
        for gname_b, ib in index.items():
            if ia >= ib:
                continue
            la, lb = link_of[gname_a], link_of[gname_b]
            if la == lb or frozenset((la, lb)) in skip:
                pair = pin.CollisionPair(ia, ib)
                if geometry.existCollisionPair(pair):
                    geometry.removeCollisionPair(pair)


def load_panda() -> RobotModel:
    """The single Panda arm (7 joints, fingers fixed open) of ``panda_orientation``."""
    return _scenario_robot("panda_orientation")


def load_dual_panda() -> RobotModel:
    """Two Pandas on a base box (14 joints, ``left_``/``right_`` prefixes, left first) of
    ``panda_dual``."""
    return _scenario_robot("panda_dual")


def _scenario_robot(name: str) -> RobotModel:
    from lpo_planner.scenarios.catalog import scenario_spec

    spec = scenario_spec(name)
    return load_robot(spec.robot, spec.path)


def ready_configuration(robot: RobotModel) -> np.ndarray:
    """The robot's rest configuration (the scenario file's ``ready_rad`` per arm), (nq,)."""
    if robot.ready_rad is None:
        raise ValueError(f"{robot.name} has no ready configuration")
    return robot.ready_rad.copy()


def configuration_from_names(
    names: Sequence[str],
    positions: Sequence[float],
    joint_names: Sequence[str],
    label: str = "joint state",
) -> np.ndarray:
    """A configuration given as (name, position) pairs, in the order of ``joint_names``.

    The names may come in any order (a permutation of ``joint_names``); every joint must appear
    exactly once, and no other.

    Args:
        names: joint names, length k.
        positions: positions, length k (rad for revolute, m for prismatic joints).
        joint_names: the robot's joint order, length n.
        label: what the state is, for the error messages (e.g. "start", "goal").

    Returns:
        Float64 array of shape (n,).

    Raises:
        ValueError: names and positions of different lengths, duplicated names, missing or
            extra joints, or a position that is NaN or infinite; the message names them.
    """
    expected = list(joint_names)
    duplicated_expected = sorted(n for n, c in Counter(expected).items() if c > 1)
    if duplicated_expected:
        raise ValueError(f"joint_names holds duplicated names {duplicated_expected}")
    names = list(names)
    try:
        values = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"{label}: position must be a flat list of numbers (rad or m), one per name"
        ) from None
    if values.ndim != 1:
        raise ValueError(
            f"{label}: position must be a flat list of numbers, got shape {values.shape}"
        )
    if values.shape[0] != len(names):
        raise ValueError(
            f"{label}: position has {values.shape[0]} entries but name has {len(names)}"
        )
    duplicated = sorted(n for n, c in Counter(names).items() if c > 1)
    if duplicated:
        raise ValueError(f"{label}: duplicated joint names {duplicated}")
    index = {name: i for i, name in enumerate(names)}
    known = set(expected)
    missing = [n for n in expected if n not in index]
    extra = [n for n in names if n not in known]
    if missing or extra:
        parts = ([f"missing joints {missing}"] if missing else []) + (
            [f"unknown joints {extra}"] if extra else []
        )
        raise ValueError(f"{label}: " + "; ".join(parts) + f" (expected {expected})")
    q = values[[index[n] for n in expected]] if expected else np.zeros(0)
    bad = [n for n, v in zip(expected, q) if not math.isfinite(v)]
    if bad:
        raise ValueError(f"{label}: non-finite positions for joints {bad}")
    return q
