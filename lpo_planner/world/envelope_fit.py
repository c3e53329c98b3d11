"""Capsules fitted around a robot's collision geometry: the envelope URDF of a new robot.

The sphere envelope (``envelope``) is built from a URDF whose links carry capsule primitives
(for the Panda, example-robot-data's ``panda_collision.urdf``). A robot without one gets it from
``fit_envelope_urdf``: per link, one capsule (a segment and a radius) containing every vertex of
the link's collision geometry (mesh vertices, box corners, points on spheres and cylinders).
A capsule is convex, so containing a mesh's vertices it contains the mesh. It is written as a
``cylinder`` of the segment's length and the radius, the form ``build_sphere_set`` reads (its
end spheres cover the capsule's caps).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

MIN_LENGTH_M = 1e-3
"""Shortest capsule segment written (a sphere-like link still gets a cylinder element)."""
WRITE_PAD_M = 1e-5
"""Added to the radius and to each end of the segment as written, covering the rounding of the
written numbers (6 decimals)."""


@dataclass(frozen=True)
class Capsule:
    """All points within ``radius_m`` of the segment ``start_m``-``end_m`` (link frame, m)."""

    start_m: np.ndarray
    end_m: np.ndarray
    radius_m: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.end_m - self.start_m))

    def volume_m3(self) -> float:
        r = self.radius_m
        return float(np.pi * r * r * self.length_m + 4.0 / 3.0 * np.pi * r**3)

    def contains(self, points: np.ndarray, tol_m: float = 1e-9) -> np.ndarray:
        """Whether each of ``points`` (N, 3) lies in the capsule."""
        axis = self.end_m - self.start_m
        denom = float(axis @ axis)
        t = np.clip((points - self.start_m) @ axis / denom, 0.0, 1.0) if denom > 0 else 0.0
        nearest = self.start_m + np.multiply.outer(t, axis)
        return np.linalg.norm(points - nearest, axis=-1) <= self.radius_m + tol_m


def _capsule_along(points: np.ndarray, u: np.ndarray) -> Capsule:
    """The capsule with axis direction ``u`` holding ``points``: the axis through the centre of
    the points' bounding rectangle across ``u``, the radius the largest distance from that line,
    the segment as short as the radius allows."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    a, b = points @ e1, points @ e2
    centre = e1 * (a.min() + a.max()) / 2 + e2 * (b.min() + b.max()) / 2
    t = points @ u
    perp = np.hypot(a - (a.min() + a.max()) / 2, b - (b.min() + b.max()) / 2)
    radius = float(perp.max())
    # a point at (t_i, d_i) is covered by [lo, hi] when lo <= t_i + w_i and hi >= t_i - w_i
    w = np.sqrt(np.maximum(radius**2 - perp**2, 0.0))
    lo, hi = float((t + w).min()), float((t - w).max())
    if lo > hi:
        lo = hi = (lo + hi) / 2
    return Capsule(centre + lo * u, centre + hi * u, radius)


def fit_capsule(points: np.ndarray) -> Capsule:
    """A capsule holding every point (N, 3): of the principal axes of the points and the three
    coordinate axes, the direction giving the smallest capsule."""
    points = np.asarray(points, dtype=float)
    centred = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    candidates = [*vectors.T, *np.eye(3)]
    fits = (_capsule_along(points, u / np.linalg.norm(u)) for u in candidates)
    return min(fits, key=Capsule.volume_m3)


def _shape_points(geometry: coal.CollisionGeometry, samples: int = 24) -> np.ndarray:
    """Points whose convex hull holds the shape, in the shape's frame (meshes: their vertices;
    boxes: corners; spheres, cylinders, capsules: circumscribed polygons)."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    if isinstance(geometry, coal.Box):
        return corners * np.asarray(geometry.halfSide)
    if isinstance(geometry, coal.Sphere):  # the circumscribed cube
        return corners * geometry.radius
    angles = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(samples)], 1) / np.cos(
        np.pi / samples
    )
    if isinstance(geometry, (coal.Cylinder, coal.Capsule)):
        r, half = geometry.radius, geometry.halfLength
        if isinstance(geometry, coal.Capsule):
            half += r
        return np.concatenate([ring * r + [0, 0, -half], ring * r + [0, 0, half]])
    if hasattr(geometry, "vertices"):
        return np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
    raise ValueError(f"cannot bound collision geometry of type {type(geometry).__name__}")


def link_capsules(model: pin.Model, geometry: pin.GeometryModel) -> dict[str, Capsule]:
    """One capsule per link with collision geometry, in the link's frame."""
    points: dict[str, list[np.ndarray]] = {}
    for obj in geometry.geometryObjects:
        frame = model.frames[obj.parentFrame]
        to_link = frame.placement.inverse() * obj.placement  # joint -> link frame
        local = _shape_points(obj.geometry)
        points.setdefault(frame.name, []).append(local @ to_link.rotation.T + to_link.translation)
    return {link: fit_capsule(np.concatenate(p)) for link, p in points.items()}


def _rpy_z_to(direction: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw of a rotation taking z onto ``direction``."""
    z = np.array([0.0, 0.0, 1.0])
    n = np.linalg.norm(direction)
    if n < 1e-12:
        return np.zeros(3)
    d = direction / n
    axis, c = np.cross(z, d), float(z @ d)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.zeros(3) if c > 0 else np.array([np.pi, 0.0, 0.0])
    return pin.rpy.matrixToRpy(pin.AngleAxis(np.arctan2(s, c), axis / s).matrix())


def fit_envelope_urdf(urdf_text: str, package_dirs: list[str]) -> tuple[str, dict[str, Capsule]]:
    """The URDF with each link's collision elements replaced by its fitted capsule.

    Returns:
        the URDF text and the capsules by link name.
    """
    model = pin.buildModelFromXML(urdf_text)
    geometry = pin.buildGeomFromUrdfString(
        model, urdf_text, pin.GeometryType.COLLISION, None, package_dirs
    )
    capsules = link_capsules(model, geometry)
    root = ET.fromstring(urdf_text)
    for link in root.findall("link"):
        for col in link.findall("collision"):
            link.remove(col)
        cap = capsules.get(link.get("name"))
        if cap is None:
            continue
        col = ET.SubElement(link, "collision")
        middle = (cap.start_m + cap.end_m) / 2
        rpy = _rpy_z_to(cap.end_m - cap.start_m)
        xyz, rpy_text = (" ".join(f"{v:.6f}" for v in x) for x in (middle, rpy))
        ET.SubElement(col, "origin", xyz=xyz, rpy=rpy_text)
        length = max(cap.length_m, MIN_LENGTH_M) + 2 * WRITE_PAD_M
        radius = f"{cap.radius_m + WRITE_PAD_M:.6f}"
        ET.SubElement(
            ET.SubElement(col, "geometry"), "cylinder", radius=radius, length=f"{length:.6f}"
        )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode"), capsules
