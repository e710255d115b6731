"""The contact fabric: the tensor of the contact normals and its anisotropy."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._common import CONTACT_TOLERANCE, particles, wall_normals
from .contacts import contacts

__all__ = ["Fabric", "fabric"]


@dataclass(frozen=True)
class Fabric:
    """Contact-normal fabric tensor (see :func:`fabric`).

    Attributes
    ----------
    tensor : (dim, dim) float64, F = <n n> over contacts (trace 1)
    deviator : (dim, dim) float64, D = F - I / dim
    eigenvalues : (dim,) float64, of F, ascending
    anisotropy : float, a: 2 (l_max - l_min) in 2D (Rothenburg & Bathurst 1989,
        E(theta) = [1 + a cos 2(theta - theta_a)] / 2 pi); sqrt(3/2 a_ij a_ij) with
        a_ij = 15/2 D_ij in 3D (a for an axisymmetric E(n) = [1 + a_ij n_i n_j] / 4 pi)
    n_contacts : int
    """

    tensor: np.ndarray
    deviator: np.ndarray
    eigenvalues: np.ndarray
    anisotropy: float
    n_contacts: int


def fabric(pack: Any, radii: Any = None, *, tolerance: float = CONTACT_TOLERANCE,
           walls: bool = False, scene: Any = None) -> Fabric:
    """Fabric tensor of the contact normals, ``F = (1 / M) sum_c n_c n_c``.

    Over the particle-particle contacts of :func:`contacts` (unit normals n from one
    centre to the other, to the nearest image across a periodic seam; the sign does not
    matter), and with ``walls=True`` also the wall and floor contacts (normal to the
    wall; radial for a cylinder's wall). F has trace 1; an isotropic fabric
    has F = I / dim. The scalar ``anisotropy`` is defined in :class:`Fabric`.

    Parameters
    ----------
    pack : Pack, or positions (N, dim) float64, m
    radii : (N,) float64, m (with positions)
    tolerance : float, relative contact tolerance (see :func:`contacts`)
    walls : bool, include the wall contacts
    scene : Scene or Domain, optional (a Pack's own by default)

    Returns
    -------
    Fabric
    """
    pos, r, domain = particles(pack, radii, scene)
    c = contacts(pos, r, tolerance=tolerance, scene=domain)
    dim = c.normals.shape[1]
    normals = c.normals
    if walls and c.wall_flags.shape[1]:
        normals = np.concatenate([normals, wall_normals(pos, c.wall_flags, domain)])
    m = normals.shape[0]
    if m == 0:
        tensor = np.full((dim, dim), math.nan)
        return Fabric(tensor=tensor, deviator=tensor,
                      eigenvalues=np.full(dim, math.nan), anisotropy=math.nan, n_contacts=0)
    tensor = normals.T @ normals / m
    dev = tensor - np.eye(dim) / dim
    eig = np.linalg.eigvalsh(tensor)
    if dim == 2:
        aniso = 2.0 * float(eig[-1] - eig[0])
    else:
        a = 7.5 * dev
        aniso = float(math.sqrt(1.5 * np.sum(a * a)))
    return Fabric(tensor=tensor, deviator=dev, eigenvalues=eig,
                  anisotropy=aniso, n_contacts=int(m))
