"""A scenario as data: the strict reader of ``config/scenarios/<name>.yaml``.

The file names the robot (URDF, SRDF, planning and locked joints, arms with their base positions
and TCP frames), the constraint from a small library of row types, the held object, the workspace
grid, the fixtures, the randomisation of the training scenes and benchmark tiers, and a few
planner and data defaults. The format is described in ``docs/scenarios.md``.

Reading is strict: an unknown key, a missing required key, a value of the wrong type or shape, an
unknown constraint type or a constraint without rows raises ``ScenarioFileError``, whose message
is one line ``<file>: <key>: <reason>``. What needs the URDF (joints and frames that must exist)
is checked when the robot is built (``kinematics.robot.load_robot``), with the same kind of
message.
"""

from __future__ import annotations

import functools
import importlib.metadata
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

Region = tuple[tuple[float, float, float], tuple[float, float, float]]
"""(lower, upper) corners of an axis-aligned box region, metres."""

CONSTRAINT_TYPES = ("axis_fixed", "closed_chain", "level")
RELATIVE_POSES = ("tray_handles",)
HELD_OBJECT_TYPES = ("cylinder", "tray")
STRUCTURE_TYPES = ("box", "board", "window_panel")
ERD_PREFIX = "example-robot-data:"


class ScenarioFileError(ValueError):
    """A scenario file that cannot be used; ``str()`` is ``<file>: <key>: <reason>``."""

    def __init__(self, path: Path | str, key: str, reason: str) -> None:
        self.path, self.key, self.reason = Path(path), key, reason
        super().__init__(f"{path}: {key}: {reason}" if key else f"{path}: {reason}")


@dataclass(frozen=True)
class ArmSpec:
    """One arm: the URDF's links and joints with ``prefix`` on their names, its base at
    ``base_xyz_m`` in the world (no rotation), its tool centre point ``tcp_frame`` (unprefixed)."""

    prefix: str
    base_xyz_m: tuple[float, float, float]
    tcp_frame: str


@dataclass(frozen=True)
class RobotSpec:
    """The robot. Joint-indexed tuples hold one arm's values (every arm is the same URDF).

    Attributes:
        urdf, srdf, envelope_urdf: resolved files; the envelope URDF has the same links with
            capsule collision primitives (the sphere envelope's source).
        package_dirs: folders that ``package://`` URIs resolve against.
        planning_joints: one arm's configuration joints, in the model's order.
        locked_joints: (joint, value) pairs turned into fixed joints (m or rad).
        base_box_m: a box centred at the world origin that the arms stand on, or None.
        grasp_links: one arm's links a held object may touch.
    """

    name: str
    urdf: Path
    srdf: Path | None
    envelope_urdf: Path
    package_dirs: tuple[Path, ...]
    planning_joints: tuple[str, ...]
    locked_joints: tuple[tuple[str, float], ...]
    arms: tuple[ArmSpec, ...]
    base_box_m: tuple[float, float, float] | None
    grasp_links: tuple[str, ...]
    acceleration_limits_rad_s2: tuple[float, ...]
    jerk_limits_rad_s3: tuple[float, ...]
    ready_rad: tuple[float, ...]


@dataclass(frozen=True)
class ConstraintSpec:
    """One entry of the constraint list.

    ``axis_fixed``: ``local_axis`` of ``frame`` stays along ``world_axis`` (2 rows).
    ``closed_chain``: T_a^-1 T_b = T(c) between ``frames`` (a, b) with the relative pose
    ``relative_pose`` of condition c in [``condition_lower``, ``condition_upper``] (6 rows).
    ``level``: the held object's normal (its local z) stays up (2 rows; needs a closed chain).
    """

    type: str
    frame: str = ""
    local_axis: tuple[float, ...] = ()
    world_axis: tuple[float, ...] = ()
    frames: tuple[str, ...] = ()
    relative_pose: str = ""
    condition_lower: tuple[float, ...] = ()
    condition_upper: tuple[float, ...] = ()
    condition_default: tuple[float, ...] = ()


@dataclass(frozen=True)
class HeldObjectSpec:
    """The held object: a ``cylinder`` (``radius_m``, ``length_m``, axis along ``axis`` of
    ``frame``, centred ``offset_m`` along the frame's z) or the closed chain's ``tray`` (its size
    and pose from c)."""

    type: str
    frame: str
    axis: str = "z"
    radius_m: float = 0.0
    length_m: float = 0.0
    offset_m: float = 0.0


@dataclass(frozen=True)
class BoxSpec:
    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]


@dataclass(frozen=True)
class BoardSpec:
    """A board of ``size_m`` at ``center_xy_m``, its height drawn from ``z_range_m``."""

    center_xy_m: tuple[float, float]
    z_range_m: tuple[float, float]
    size_m: tuple[float, float, float]


@dataclass(frozen=True)
class WindowPanelSpec:
    """A panel normal to world ``axis`` at ``at_m`` spanning [``lower_m``, ``upper_m``] in the
    other two axes (increasing order), with one window whose size and centre are drawn from the
    ranges ``window_size_m`` and ``window_centre_m`` (one (lo, hi) per panel axis)."""

    axis: int
    at_m: float
    lower_m: tuple[float, float]
    upper_m: tuple[float, float]
    window_size_m: tuple[tuple[float, float], tuple[float, float]]
    window_centre_m: tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class SceneSpec:
    """The training scenes and standard problems (``scenes.make_problem``).

    Attributes:
        start_region_m, goal_region_m: where the held point lies at start and goal.
        clutter_region_m: where random box centres are drawn.
        boxes: random boxes per scene; box_edge_m: (min, max) edge, metres.
        first_box_on_direct_path: the first box is centred where the held point is halfway
            along the obstacle-free direct geodesic.
        goal_from_start: the goal is walked from the start (one inverse-kinematics branch).
        level_endpoints: start and goal are drawn with the held object level.
    """

    start_region_m: Region
    goal_region_m: Region
    clutter_region_m: Region
    boxes: int
    box_edge_m: tuple[float, float]
    first_box_on_direct_path: bool = False
    goal_from_start: bool = False
    level_endpoints: bool = False


@dataclass(frozen=True)
class HardTierSpec:
    """The hard tier: ``structure`` (placed first), then ``boxes`` boxes along the direct path;
    endpoint regions default to the scenes'."""

    start_region_m: Region | None
    goal_region_m: Region | None
    boxes: int
    box_edge_m: tuple[float, float]
    structure: tuple[BoxSpec | BoardSpec | WindowPanelSpec, ...]


@dataclass(frozen=True)
class ForeignTierSpec:
    """The foreign tier: endpoint regions and ``reach_m``, where its boxes are drawn."""

    start_region_m: Region
    goal_region_m: Region
    reach_m: Region


@dataclass(frozen=True)
class ScenarioSpec:
    """Everything a scenario file says (see the module docstring)."""

    name: str
    path: Path
    seed_stream: int
    robot: RobotSpec
    constraints: tuple[ConstraintSpec, ...]
    held_object: HeldObjectSpec
    grid_lower_m: tuple[float, float, float]
    grid_upper_m: tuple[float, float, float]
    fixtures: tuple[BoxSpec, ...]
    scenes: SceneSpec
    hard: HardTierSpec
    foreign: ForeignTierSpec
    latent_dim: int
    fallback_replans: int
    label_max_iterations: int

    def error(self, key: str, reason: str) -> ScenarioFileError:
        """A ``ScenarioFileError`` naming this file."""
        return ScenarioFileError(self.path, key, reason)


@functools.lru_cache(maxsize=1)
def example_robot_data_share() -> Path:
    """The ``share`` folder of the installed example-robot-data (``package://`` URIs resolve
    against it; its robots are under ``example-robot-data/robots``)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:  # pragma: no cover - install error
        raise RuntimeError("example-robot-data is not installed") from exc
    for f in dist.files or []:
        if "example-robot-data/robots/" in str(f).replace("\\", "/"):
            path = Path(dist.locate_file(f))
            while path.name != "robots":
                path = path.parent
            return path.parents[1]
    raise RuntimeError("example-robot-data has no share/example-robot-data/robots folder")


def resolve_file(text: str, base: Path) -> Path:
    """``example-robot-data:<path under robots/>`` in the installed example-robot-data, an
    absolute path, or a path relative to ``base``."""
    if text.startswith(ERD_PREFIX):
        return example_robot_data_share() / "example-robot-data/robots" / text[len(ERD_PREFIX) :]
    return Path(text) if Path(text).is_absolute() else base / text


class _Reader:
    """Typed access to the parsed YAML with errors naming the file and the key path."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, reason: str) -> ScenarioFileError:
        return ScenarioFileError(self.path, key, reason)

    def mapping(
        self, node: Any, key: str, required: tuple[str, ...], optional: tuple[str, ...] = ()
    ) -> dict:
        if not isinstance(node, dict):
            raise self.fail(key, f"must be a mapping, got {type(node).__name__}")
        unknown = sorted(set(map(str, node)) - set(required) - set(optional))
        if unknown:
            known = ", ".join(required + optional)
            raise self.fail(
                f"{key}.{unknown[0]}" if key else unknown[0], f"unknown key; known: {known}"
            )
        missing = [k for k in required if k not in node]
        if missing:
            raise self.fail(f"{key}.{missing[0]}" if key else missing[0], "missing")
        return node

    def number(self, node: Any, key: str, integer: bool = False, minimum: float | None = None):
        if isinstance(node, bool) or not isinstance(node, (int, float)):
            raise self.fail(key, f"must be a number, got {node!r}")
        if integer and not isinstance(node, int):
            raise self.fail(key, f"must be an integer, got {node!r}")
        if not np.isfinite(node):
            raise self.fail(key, f"must be finite, got {node!r}")
        if minimum is not None and node < minimum:
            raise self.fail(key, f"must be at least {minimum}, got {node!r}")
        return int(node) if integer else float(node)

    def numbers(self, node: Any, key: str, n: int | None = None) -> tuple[float, ...]:
        if not isinstance(node, list):
            raise self.fail(key, f"must be a list of numbers, got {node!r}")
        if n is not None and len(node) != n:
            raise self.fail(key, f"must have {n} values, got {len(node)}")
        return tuple(self.number(v, f"{key}[{i}]") for i, v in enumerate(node))

    def interval(self, node: Any, key: str) -> tuple[float, float]:
        lo, hi = self.numbers(node, key, 2)
        if lo > hi:
            raise self.fail(key, f"lower {lo} exceeds upper {hi}")
        return lo, hi

    def region(self, node: Any, key: str) -> Region:
        if not isinstance(node, list) or len(node) != 2:
            raise self.fail(key, "must be [[x, y, z] lower, [x, y, z] upper] (metres)")
        lo, hi = self.numbers(node[0], f"{key}[0]", 3), self.numbers(node[1], f"{key}[1]", 3)
        if any(a > b for a, b in zip(lo, hi)):
            raise self.fail(key, f"lower corner {list(lo)} exceeds upper {list(hi)}")
        return lo, hi

    def text(self, node: Any, key: str, choices: tuple[str, ...] = ()) -> str:
        if not isinstance(node, str):
            raise self.fail(key, f"must be a string, got {node!r}")
        if choices and node not in choices:
            raise self.fail(key, f"unknown {node!r}; known: {', '.join(choices)}")
        return node

    def names(self, node: Any, key: str) -> tuple[str, ...]:
        if not isinstance(node, list) or not node:
            raise self.fail(key, "must be a non-empty list of names")
        return tuple(self.text(v, f"{key}[{i}]") for i, v in enumerate(node))

    def flag(self, node: Any, key: str) -> bool:
        if not isinstance(node, bool):
            raise self.fail(key, f"must be true or false, got {node!r}")
        return node

    def file(self, node: Any, key: str) -> Path:
        """``example-robot-data:<path under robots/>``, an absolute path, or a path relative to
        the scenario file's folder; must exist."""
        text = self.text(node, key)
        path = resolve_file(text, self.path.parent)
        if not path.is_file():
            raise self.fail(key, f"no such file {text!r}")
        return path


def _robot(r: _Reader, node: Any) -> RobotSpec:
    k = "robot"
    m = r.mapping(
        node,
        k,
        (
            "name",
            "urdf",
            "envelope_urdf",
            "planning_joints",
            "arms",
            "grasp_links",
            "acceleration_limits_rad_s2",
            "jerk_limits_rad_s3",
            "ready_rad",
        ),
        ("srdf", "package_dirs", "locked_joints", "base_box_m"),
    )
    joints = r.names(m["planning_joints"], f"{k}.planning_joints")
    n = len(joints)
    locked = m.get("locked_joints") or {}
    if not isinstance(locked, dict):
        raise r.fail(f"{k}.locked_joints", "must be a mapping of joint name to value")
    arms = m["arms"]
    if not isinstance(arms, list) or not arms:
        raise r.fail(f"{k}.arms", "must be a non-empty list of arms")
    arm_specs = []
    for i, a in enumerate(arms):
        key = f"{k}.arms[{i}]"
        a = r.mapping(a, key, ("prefix", "tcp_frame"), ("base_xyz_m",))
        base = r.numbers(a.get("base_xyz_m", [0.0, 0.0, 0.0]), f"{key}.base_xyz_m", 3)
        arm_specs.append(
            ArmSpec(
                r.text(a["prefix"], f"{key}.prefix"),
                base,
                r.text(a["tcp_frame"], f"{key}.tcp_frame"),
            )
        )
    if len({a.prefix for a in arm_specs}) != len(arm_specs):
        raise r.fail(f"{k}.arms", "every arm needs its own prefix")
    dirs = m.get("package_dirs") or []
    if not isinstance(dirs, list):
        raise r.fail(f"{k}.package_dirs", "must be a list of folders")
    package_dirs = [example_robot_data_share()] + [
        (Path(d) if Path(d).is_absolute() else r.path.parent / d)
        for d in (r.text(d, f"{k}.package_dirs[{i}]") for i, d in enumerate(dirs))
    ]
    per_joint = {}
    for key in ("acceleration_limits_rad_s2", "jerk_limits_rad_s3", "ready_rad"):
        per_joint[key] = r.numbers(m[key], f"{k}.{key}", n)
    if any(
        v <= 0
        for key in ("acceleration_limits_rad_s2", "jerk_limits_rad_s3")
        for v in per_joint[key]
    ):
        raise r.fail(f"{k}.acceleration_limits_rad_s2", "limits must be positive")
    return RobotSpec(
        name=r.text(m["name"], f"{k}.name"),
        urdf=r.file(m["urdf"], f"{k}.urdf"),
        srdf=r.file(m["srdf"], f"{k}.srdf") if m.get("srdf") is not None else None,
        envelope_urdf=r.file(m["envelope_urdf"], f"{k}.envelope_urdf"),
        package_dirs=tuple(package_dirs),
        planning_joints=joints,
        locked_joints=tuple(
            (r.text(j, f"{k}.locked_joints"), r.number(v, f"{k}.locked_joints.{j}"))
            for j, v in locked.items()
        ),
        arms=tuple(arm_specs),
        base_box_m=(
            r.numbers(m["base_box_m"], f"{k}.base_box_m", 3) if "base_box_m" in m else None
        ),
        grasp_links=r.names(m["grasp_links"], f"{k}.grasp_links"),
        **per_joint,
    )


def _constraints(r: _Reader, node: Any) -> tuple[ConstraintSpec, ...]:
    if not isinstance(node, list) or not node:
        raise r.fail("constraint", "no rows: give a list of at least one constraint")
    out = []
    for i, c in enumerate(node):
        key = f"constraint[{i}]"
        if not isinstance(c, dict) or "type" not in c:
            raise r.fail(key, f"must be a mapping with a type ({', '.join(CONSTRAINT_TYPES)})")
        kind = r.text(c["type"], f"{key}.type", CONSTRAINT_TYPES)
        if kind == "axis_fixed":
            m = r.mapping(c, key, ("type", "frame", "local_axis", "world_axis"))
            axes = {}
            for a in ("local_axis", "world_axis"):
                axes[a] = r.numbers(m[a], f"{key}.{a}", 3)
                if np.linalg.norm(axes[a]) < 1e-9:
                    raise r.fail(f"{key}.{a}", "must not be zero")
            out.append(ConstraintSpec(kind, frame=r.text(m["frame"], f"{key}.frame"), **axes))
        elif kind == "closed_chain":
            m = r.mapping(c, key, ("type", "frames", "relative_pose", "condition"))
            frames = r.names(m["frames"], f"{key}.frames")
            if len(frames) != 2:
                raise r.fail(f"{key}.frames", f"a closed chain joins 2 frames, got {len(frames)}")
            pose = r.text(m["relative_pose"], f"{key}.relative_pose", RELATIVE_POSES)
            cond = r.mapping(m["condition"], f"{key}.condition", ("lower", "upper", "default"))
            lo, hi, dflt = (
                r.numbers(cond[b], f"{key}.condition.{b}", 3)
                for b in ("lower", "upper", "default")
            )
            if any(not (a <= d <= b) for a, d, b in zip(lo, dflt, hi)):
                raise r.fail(f"{key}.condition", "default must lie within [lower, upper]")
            out.append(
                ConstraintSpec(
                    kind,
                    frames=frames,
                    relative_pose=pose,
                    condition_lower=lo,
                    condition_upper=hi,
                    condition_default=dflt,
                )
            )
        else:
            r.mapping(c, key, ("type",))
            out.append(ConstraintSpec(kind))
    kinds = [c.type for c in out]
    if kinds.count("closed_chain") > 1:
        raise r.fail("constraint", "at most one closed_chain")
    if "level" in kinds and "closed_chain" not in kinds:
        raise r.fail("constraint", "level keeps the closed chain's tray level: add a closed_chain")
    if kinds.count("level") > 1:
        raise r.fail("constraint", "at most one level")
    return tuple(out)


def _held_object(r: _Reader, node: Any, constraints) -> HeldObjectSpec:
    k = "held_object"
    if not isinstance(node, dict) or "type" not in node:
        raise r.fail(k, f"must be a mapping with a type ({', '.join(HELD_OBJECT_TYPES)})")
    kind = r.text(node["type"], f"{k}.type", HELD_OBJECT_TYPES)
    if kind == "tray":
        m = r.mapping(node, k, ("type", "frame"))
        if not any(c.type == "closed_chain" for c in constraints):
            raise r.fail(f"{k}.type", "a tray is sized by the closed chain's condition: add one")
        return HeldObjectSpec(kind, r.text(m["frame"], f"{k}.frame"))
    m = r.mapping(node, k, ("type", "frame", "axis", "radius_m", "length_m"), ("offset_m",))
    return HeldObjectSpec(
        kind,
        r.text(m["frame"], f"{k}.frame"),
        axis=r.text(m["axis"], f"{k}.axis", ("x", "y", "z")),
        radius_m=r.number(m["radius_m"], f"{k}.radius_m", minimum=1e-4),
        length_m=r.number(m["length_m"], f"{k}.length_m", minimum=1e-4),
        offset_m=r.number(m.get("offset_m", 0.0), f"{k}.offset_m"),
    )


def _box(r: _Reader, node: Any, key: str) -> BoxSpec:
    m = r.mapping(node, key, ("center_m", "size_m"))
    size = r.numbers(m["size_m"], f"{key}.size_m", 3)
    if min(size) <= 0:
        raise r.fail(f"{key}.size_m", "edges must be positive")
    return BoxSpec(r.numbers(m["center_m"], f"{key}.center_m", 3), size)


def _structure_item(r: _Reader, node: Any, key: str):
    if not isinstance(node, dict) or len(node) != 1:
        raise r.fail(key, f"must be one of {', '.join(STRUCTURE_TYPES)}: {{...}}")
    ((kind, body),) = node.items()
    r.text(kind, key, STRUCTURE_TYPES)
    key = f"{key}.{kind}"
    if kind == "box":
        return _box(r, body, key)
    if kind == "board":
        m = r.mapping(body, key, ("center_xy_m", "z_range_m", "size_m"))
        return BoardSpec(
            r.numbers(m["center_xy_m"], f"{key}.center_xy_m", 2),
            r.interval(m["z_range_m"], f"{key}.z_range_m"),
            r.numbers(m["size_m"], f"{key}.size_m", 3),
        )
    m = r.mapping(
        body, key, ("axis", "at_m", "lower_m", "upper_m", "window_size_m", "window_centre_m")
    )
    axis = r.number(m["axis"], f"{key}.axis", integer=True)
    if axis not in (0, 1, 2):
        raise r.fail(f"{key}.axis", f"must be 0, 1 or 2 (x, y, z), got {axis}")
    ranges = {}
    for name in ("window_size_m", "window_centre_m"):
        v = m[name]
        if not isinstance(v, list) or len(v) != 2:
            raise r.fail(f"{key}.{name}", "must be two [lo, hi] ranges, one per panel axis")
        ranges[name] = tuple(r.interval(x, f"{key}.{name}[{i}]") for i, x in enumerate(v))
    return WindowPanelSpec(
        axis,
        r.number(m["at_m"], f"{key}.at_m"),
        r.numbers(m["lower_m"], f"{key}.lower_m", 2),
        r.numbers(m["upper_m"], f"{key}.upper_m", 2),
        **ranges,
    )


def _scenes(r: _Reader, node: Any) -> SceneSpec:
    k = "scenes"
    m = r.mapping(
        node,
        k,
        ("start_region_m", "goal_region_m", "clutter_region_m", "boxes", "box_edge_m"),
        ("first_box_on_direct_path", "goal_from_start", "level_endpoints"),
    )
    return SceneSpec(
        *(
            r.region(m[x], f"{k}.{x}")
            for x in ("start_region_m", "goal_region_m", "clutter_region_m")
        ),
        boxes=r.number(m["boxes"], f"{k}.boxes", integer=True, minimum=0),
        box_edge_m=r.interval(m["box_edge_m"], f"{k}.box_edge_m"),
        **{
            f: r.flag(m[f], f"{k}.{f}")
            for f in ("first_box_on_direct_path", "goal_from_start", "level_endpoints")
            if f in m
        },
    )


def _tiers(r: _Reader, node: Any) -> tuple[HardTierSpec, ForeignTierSpec]:
    m = r.mapping(node, "tiers", ("hard", "foreign"))
    k = "tiers.hard"
    h = r.mapping(
        m["hard"], k, ("boxes", "box_edge_m"), ("start_region_m", "goal_region_m", "structure")
    )
    structure = h.get("structure") or []
    if not isinstance(structure, list):
        raise r.fail(f"{k}.structure", "must be a list")
    hard = HardTierSpec(
        *(
            r.region(h[x], f"{k}.{x}") if x in h else None
            for x in ("start_region_m", "goal_region_m")
        ),
        boxes=r.number(h["boxes"], f"{k}.boxes", integer=True, minimum=0),
        box_edge_m=r.interval(h["box_edge_m"], f"{k}.box_edge_m"),
        structure=tuple(
            _structure_item(r, s, f"{k}.structure[{i}]") for i, s in enumerate(structure)
        ),
    )
    k = "tiers.foreign"
    f = r.mapping(m["foreign"], k, ("start_region_m", "goal_region_m", "reach_m"))
    foreign = ForeignTierSpec(
        *(r.region(f[x], f"{k}.{x}") for x in ("start_region_m", "goal_region_m", "reach_m"))
    )
    return hard, foreign


TOP_KEYS = (
    "seed_stream",
    "robot",
    "constraint",
    "held_object",
    "grid",
    "fixtures",
    "scenes",
    "tiers",
    "networks",
    "planner",
    "data",
)


def read_scenario_file(path: Path | str) -> ScenarioSpec:
    """Read and check one scenario file; its name is the file's stem.

    Raises:
        ScenarioFileError: the file does not exist, is not YAML, or breaks the format.
    """
    path = Path(path)
    r = _Reader(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise r.fail("", f"cannot be read ({exc.strerror or exc})") from None
    except yaml.YAMLError as exc:
        raise r.fail("", f"not valid YAML ({' '.join(str(exc).split())})") from None
    m = r.mapping(raw, "", TOP_KEYS, ())
    constraints = _constraints(r, m["constraint"])
    grid = r.mapping(m["grid"], "grid", ("lower_m", "upper_m"))
    lower, upper = r.region([grid["lower_m"], grid["upper_m"]], "grid")
    fixtures = m["fixtures"] or []
    if not isinstance(fixtures, list):
        raise r.fail("fixtures", "must be a list of {center_m, size_m} boxes")
    networks = r.mapping(m["networks"], "networks", ("latent_dim",))
    planner = r.mapping(m["planner"], "planner", ("fallback_replans",))
    data = r.mapping(m["data"], "data", ("label_max_iterations",))
    hard, foreign = _tiers(r, m["tiers"])
    return ScenarioSpec(
        name=path.stem,
        path=path,
        seed_stream=r.number(m["seed_stream"], "seed_stream", integer=True, minimum=0),
        robot=_robot(r, m["robot"]),
        constraints=constraints,
        held_object=_held_object(r, m["held_object"], constraints),
        grid_lower_m=lower,
        grid_upper_m=upper,
        fixtures=tuple(_box(r, b, f"fixtures[{i}]") for i, b in enumerate(fixtures)),
        scenes=_scenes(r, m["scenes"]),
        hard=hard,
        foreign=foreign,
        latent_dim=r.number(
            networks["latent_dim"], "networks.latent_dim", integer=True, minimum=1
        ),
        fallback_replans=r.number(
            planner["fallback_replans"], "planner.fallback_replans", integer=True, minimum=0
        ),
        label_max_iterations=r.number(
            data["label_max_iterations"], "data.label_max_iterations", integer=True, minimum=1
        ),
    )
