"""The coordinates of a study's ensemble, one per sweep, and the check that they can be
stored (docs/studies.md, "Sweep values")."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import xarray as xr

from ..errors import ParameterError
from .sweeps import Sweep


def sweep_coordinate(sweep: Sweep) -> np.ndarray:
    """The coordinate values of a sweep's dimension (docs/studies.md).

    Booleans stay booleans, integers int64, numbers float64 and strings strings; a sweep
    whose values mix kinds (``["auto", 1e-4]``) or are lists (vectors) is labelled by
    text: a string as it is, anything else as JSON (``"0.0001"``, ``"[1.0, 0.0, 0.0]"``).

    Raises
    ------
    ParameterError
        When two values would be stored as the same label, or an integer does not fit
        64 bits.
    """
    values = list(sweep.labels)
    if all(isinstance(v, bool) for v in values):
        out = np.array(values, dtype=bool)
    elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        if not all(-(2**63) <= v < 2**63 for v in values):
            raise ParameterError(f"sweep {sweep.source!r}: the values {values} do not fit a "
                                 "64-bit integer coordinate")
        out = np.array(values, dtype=np.int64)
    elif all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        out = np.array(values, dtype=np.float64)
    elif all(isinstance(v, str) for v in values):
        out = np.array(values, dtype=object)
    else:
        out = np.array([v if isinstance(v, str) else json.dumps(v) for v in values],
                       dtype=object)
    if len(set(out.tolist())) != len(values):
        raise ParameterError(f"sweep {sweep.source!r}: the values {values} would be stored "
                             f"as the labels {out.tolist()}, which are not all different")
    return out


def coordinates(sweeps: Sequence[Sweep], packs: int) -> dict[str, Any]:
    """The ensemble's coordinates: ``pack`` and one per sweep, as (dims, values, attrs)."""
    coords: dict[str, Any] = {"pack": ("pack", np.arange(packs),
                                       {"long_name": "pack number in the cell", "units": "1"})}
    for s in sweeps:
        coords[s.name] = (s.name, sweep_coordinate(s),
                          {"long_name": f"swept {s.name}", "units": "1"})
    return coords


def check_storable(sweeps: Sequence[Sweep], packs: int = 1) -> None:
    """Encode a study's coordinates as the ensemble will store them
    (xarray's CF encoding, in memory: no file, no netCDF call), so that a value that
    cannot be stored is refused before the first pack runs (ParameterError naming the
    sweep)."""
    from xarray.conventions import encode_cf_variable

    for name, (dims, values, attrs) in coordinates(sweeps, packs).items():
        try:
            encoded = encode_cf_variable(xr.Variable(dims, values, attrs), name=name)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ParameterError(f"sweep {name!r}: its values cannot be stored in the "
                                 f"study's netCDF ensemble: {exc}") from None
        if encoded.dtype.kind not in "biufSUO":
            raise ParameterError(f"sweep {name!r}: its values (stored as {encoded.dtype}) "
                                 "cannot be stored in the study's netCDF ensemble")
