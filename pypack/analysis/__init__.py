"""Pack analysis: contacts and coordination, bond-orientational order (psi6, Steinhardt
Q_l), the radial distribution function, density profiles and the contact fabric.

Every function takes a :class:`pypack.Pack` or ``(positions, radii)`` arrays (and, for
arrays, an optional ``scene`` -- a :class:`pypack.Scene` or its ``domain`` -- where the
walls matter) and returns a small frozen result object. ``.mean`` is always the mean of
a per-particle measure (held in ``.per_particle``); tensors, densities and global order
parameters have their own names. Contacts and cutoff neighbours come from the compiled
linked-cell grid (:func:`pypack.neighbour_pairs`), the k nearest neighbours from a k-d
tree (:class:`scipy.spatial.cKDTree`); the rest is vectorised NumPy over the pair list.

Conventions: 2D packs have x horizontal and y vertical, 3D packs z vertical; walls at
x = 0, L (and y = 0, B in 3D) and the floor at 0 (``docs/model.md`` §1-2). A cylinder
(``domain.shape = "cylinder"``) has its curved wall at the distance R from the vertical
axis x = y = 0 and the floor; a periodic box (``domain.periodic``) the floor only, its
lateral axes being periodic: there pairs, neighbours and bond vectors are minimum images
across the seams. Lengths in m.

Modules
-------
contacts
    :func:`touching_pairs`, :func:`wall_touches`, :func:`contacts_per_particle` (the
    one place contacts are counted), :func:`contacts`, :func:`coordination`
neighbours
    the neighbour rules of the bond order: k nearest, cutoff, contacts
order
    :func:`hexatic` (psi6, 2D) and :func:`steinhardt` (Q_l, 3D)
structure
    :func:`rdf`, :func:`density_profile`, :func:`wall_profile`
radial
    the part of a sphere inside a coaxial cylinder, for a cylinder's radial profile
fabric
    :func:`fabric`

The functions :func:`contacts` and :func:`fabric` share their names with their modules
and hide them as attributes of the package: import from the modules with ``from
pypack.analysis.contacts import touching_pairs`` (the three contact primitives are also
here, ``pypack.analysis.touching_pairs``).
"""

from __future__ import annotations

from . import measures, neighbours, order, radial, structure  # noqa: F401 - analysis.order etc.
from ._common import CONTACT_TOLERANCE, NeighbourRule  # noqa: F401 - analysis.NeighbourRule
from .contacts import (
    Contacts,
    Coordination,
    contacts,
    contacts_per_particle,
    coordination,
    touching_pairs,
    wall_touches,
)
from .fabric import Fabric, fabric
from .order import Hexatic, Steinhardt, hexatic, steinhardt
from .structure import RDF, Profile, density_profile, rdf, wall_profile

__all__ = [
    "CONTACT_TOLERANCE", "Contacts", "Coordination", "Fabric", "Hexatic", "Profile", "RDF",
    "Steinhardt", "contacts", "contacts_per_particle", "coordination", "density_profile",
    "fabric", "hexatic", "rdf", "steinhardt", "touching_pairs", "wall_profile", "wall_touches",
]
