"""The stance foot's contact rows: ZMP inside the sole, positive normal force, friction pyramid.

On the contact wrench w = (f, n) at the sole frame's origin (world axes: the
sole lies flat at the origin), the ZMP is p = (-n_y / f_z, n_x / f_z). Each
condition is linear in w once multiplied by f_z > 0:

    -f_z                         <= -fz_min
    -n_y - (x_max - margin) f_z  <= 0      p_x <= x_max - margin
     n_y + (x_min + margin) f_z  <= 0      p_x >= x_min + margin
     n_x - (y_max - margin) f_z  <= 0      p_y <= y_max - margin
    -n_x + (y_min + margin) f_z  <= 0      p_y >= y_min + margin
    +-f_x - mu' f_z <= 0,  +-f_y - mu' f_z <= 0,   mu' = mu / sqrt(2)

(the pyramid inscribed in the friction cone). The moment about the normal is
not limited. The wrench is affine in qddot, so in u through
qddot = D^-1 (u - h): these are the rows A_ZMP u <= b_ZMP of the paper's
case 2, stacked under the torque bounds.

A planar robot (``[contact].planar``: every joint turns about the sole's y
axis, so f_y, n_x and n_z vanish) keeps only the sagittal rows: f_z >=
fz_min, the two ZMP x rows, and |f_x| <= mu f_z (the cone's own section in
the plane, no pyramid factor); y_min and y_max are then the sole's width for
a plant's collision box and enter no row.
"""

from __future__ import annotations

import numpy as np

from .spec import ContactSpec


def contact_rows(c: ContactSpec) -> tuple[np.ndarray, np.ndarray]:
    """(C, d): the rows C w <= d on the wrench w = (f_x, f_y, f_z, n_x, n_y, n_z)."""
    fz = 2
    if c.planar:
        mu = c.friction
        rows = [
            ({fz: -1.0}, -c.fz_min),
            ({4: -1.0, fz: -(c.x_max - c.margin)}, 0.0),
            ({4: 1.0, fz: (c.x_min + c.margin)}, 0.0),
            ({0: 1.0, fz: -mu}, 0.0),
            ({0: -1.0, fz: -mu}, 0.0),
        ]
    else:
        mu = c.friction / np.sqrt(2.0)
        rows = [
            ({fz: -1.0}, -c.fz_min),
            ({4: -1.0, fz: -(c.x_max - c.margin)}, 0.0),
            ({4: 1.0, fz: (c.x_min + c.margin)}, 0.0),
            ({3: 1.0, fz: -(c.y_max - c.margin)}, 0.0),
            ({3: -1.0, fz: (c.y_min + c.margin)}, 0.0),
            ({0: 1.0, fz: -mu}, 0.0),
            ({0: -1.0, fz: -mu}, 0.0),
            ({1: 1.0, fz: -mu}, 0.0),
            ({1: -1.0, fz: -mu}, 0.0),
        ]
    assert len(rows) == c.rows
    C = np.zeros((len(rows), 6))
    d = np.zeros(len(rows))
    for i, (coef, rhs) in enumerate(rows):
        for k, v in coef.items():
            C[i, k] = v
        d[i] = rhs
    return C, d


def zmp(w: np.ndarray) -> tuple[float, float, float]:
    """(p_x, p_y, f_z) of a contact wrench."""
    return float(-w[4] / w[2]), float(w[3] / w[2]), float(w[2])


def zmp_margin(c: ContactSpec, z: np.ndarray) -> np.ndarray:
    """Per row of z = (p_x, p_y, f_z), the ZMP's distance to the sole's nearest edge (m; x only if planar)."""
    z = np.atleast_2d(z)
    edges = [z[:, 0] - c.x_min, c.x_max - z[:, 0]]
    if not c.planar:
        edges += [z[:, 1] - c.y_min, c.y_max - z[:, 1]]
    return np.minimum.reduce(edges)
