"""A foot's contact face from its collision mesh, for the scaffold's sole (codegen/scaffold.py).

Published URDFs often give the foot a mesh as its only collision geometry
(Talos's ``ankle_X_collision.stl``, JVRC-1's ``*_ANKLE_P_S.dae``). The mesh
is loaded with the loader Pinocchio's collision models use (coal, formerly
hpp-fcl: assimp underneath, so STL, DAE and OBJ), its vertices put in the
foot frame, and the contact face taken as the mesh's part within
``BAND`` of its lowest point: the vertices there and the points where the
triangles' edges cross the plane ``BAND`` above it (so the footprint does not
depend on where the tessellation put its vertices). A coarse collision
mesh's flat underside is not flat to better than about a millimetre (Talos's:
0.95 mm between its lowest and highest bottom vertex) and its edges are
rounded, so the band is a few millimetres: 5 mm. On Talos the footprint is
0.200 x 0.120 m 1 mm above the lowest point, 0.212 x 0.130 m at 5 mm and
0.218 x 0.134 m at 10 mm (the box the example-robot-data ``talos_full_v2_box``
variant gives the foot is 0.21 x 0.13 m), which is why the scaffold marks the
result ``CHECK``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

BAND = 0.005   # m above the mesh's lowest point


def mesh_path(filename: str, urdf: Path) -> tuple[Path | None, str]:
    """The file a URDF ``<mesh filename=...>`` names, or None and why not."""
    if filename.startswith("package://"):
        from robot.package_path import resolve

        pkg, _, rel = filename[len("package://"):].lstrip("/").partition("/")
        return resolve(pkg, rel)
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    p = Path(filename)
    p = p if p.is_absolute() else urdf.resolve().parent / p
    return (p, "") if p.is_file() else (None, f"no such file {p}")


def load_mesh(path: Path, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) scaled, triangles (m, 3) vertex indices) of a mesh file."""
    try:
        import coal as fcl
    except ImportError:   # Pinocchio 2 wheels bundle hpp-fcl instead, with the same loader
        import hppfcl as fcl
    m = fcl.MeshLoader().load(str(path), np.asarray(scale, float))
    V = np.array(m.vertices(), dtype=float).reshape(-1, 3)
    T = np.array([[m.tri_indices(i)[k] for k in range(3)] for i in range(m.num_tris)], dtype=int).reshape(-1, 3)
    return V, T


def contact_face(V: np.ndarray, T: np.ndarray, band: float = BAND) -> tuple[float, np.ndarray]:
    """(the lowest z, the points of the mesh within ``band`` of it): the vertices there and the edges'
    crossings of the plane ``band`` above it. V in the sole's frame orientation (z up)."""
    z0 = float(V[:, 2].min())
    zc = z0 + band
    E = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    p, q = V[E[:, 0]], V[E[:, 1]]
    cross = (p[:, 2] - zc) * (q[:, 2] - zc) < 0
    p, q = p[cross], q[cross]
    t = (zc - p[:, 2]) / (q[:, 2] - p[:, 2])
    return z0, np.vstack([V[V[:, 2] <= zc], p + t[:, None] * (q - p)])


__all__ = ["BAND", "contact_face", "load_mesh", "mesh_path"]
