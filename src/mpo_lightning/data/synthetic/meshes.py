"""Vectorised mesh primitives for procedural scenes: many boxes, cylinders or blobs at once."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache

import numpy as np


@dataclass
class MeshParts:
    """Triangles of a scene with one material id per triangle."""

    vertices: list[np.ndarray] = field(default_factory=list)
    triangles: list[np.ndarray] = field(default_factory=list)
    materials: list[np.ndarray] = field(default_factory=list)
    _offset: int = 0

    def add(self, vertices: np.ndarray, triangles: np.ndarray, material: int) -> None:
        if len(triangles) == 0:
            return
        self.vertices.append(vertices.reshape(-1, 3))
        self.triangles.append(triangles.reshape(-1, 3) + self._offset)
        self.materials.append(np.full(triangles.size // 3, material, np.int32))
        self._offset += vertices.size // 3

    def merged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (np.concatenate(self.vertices).astype(np.float32),
                np.concatenate(self.triangles).astype(np.uint32),
                np.concatenate(self.materials))


@cache
def _template(kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Unit shapes: box [-.5,.5]^2 x [0,1]; cylinder r=1, z in [0,1]; blob = unit sphere;
    prism = gable roof over [-.5,.5]^2, ridge along x at z=1."""
    import open3d as o3d

    if kind == "box":
        m = o3d.geometry.TriangleMesh.create_box(1.0, 1.0, 1.0)
        v = np.asarray(m.vertices) - [0.5, 0.5, 0.0]
    elif kind == "cylinder":
        m = o3d.geometry.TriangleMesh.create_cylinder(radius=1.0, height=1.0, resolution=8, split=1)
        v = np.asarray(m.vertices) + [0.0, 0.0, 0.5]
    elif kind == "blob":
        m = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=4)
        v = np.asarray(m.vertices)
    elif kind == "prism":
        v = np.array([[-.5, -.5, 0], [.5, -.5, 0], [.5, .5, 0], [-.5, .5, 0], [-.5, 0, 1], [.5, 0, 1]])
        f = np.array([[0, 1, 5], [0, 5, 4], [3, 4, 5], [3, 5, 2], [0, 4, 3], [1, 2, 5], [0, 2, 1],
                      [0, 3, 2]])
        return v.astype(np.float32), f.astype(np.int64)
    else:
        raise KeyError(kind)
    return v.astype(np.float32), np.asarray(m.triangles).astype(np.int64)


def instances(kind: str, centers: np.ndarray, sizes: np.ndarray, yaws: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """K copies of a template scaled by ``sizes`` (K, 3), turned by ``yaws`` about z and moved
    to ``centers`` (K, 3, base of the shape). Returns vertices (K*V, 3), triangles (K*T, 3)."""
    v, f = _template(kind)
    centers = np.asarray(centers, np.float32).reshape(-1, 3)
    k = len(centers)
    if k == 0:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int64)
    sizes = np.broadcast_to(np.asarray(sizes, np.float32), (k, 3))
    local = v[None] * sizes[:, None, :]
    if yaws is not None:
        c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
        lx, ly = local[..., 0].copy(), local[..., 1].copy()
        local[..., 0] = c * lx - s * ly
        local[..., 1] = s * lx + c * ly
    verts = local + centers[:, None, :]
    tris = f[None] + (np.arange(k) * len(v))[:, None, None]
    return verts.reshape(-1, 3), tris.reshape(-1, 3)


def quad(x0: float, x1: float, y0: float, y1: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal rectangle (ground, ceiling)."""
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], np.float32)
    return v, np.array([[0, 1, 2], [0, 2, 3]])
