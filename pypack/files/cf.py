"""The CF-1.10 form of a study file on disk, and the view :func:`pypack.open_study` gives.

In memory (what :func:`pypack.run_study` and :func:`pypack.open_study` return) each
sweep's dimension is indexed by the swept values themselves, so that
``ds.sel(rotations=True, example="5.1")`` works. CF coordinate variables must be
numeric, strictly monotonic and without fill values, and CF has no boolean type, so the
file stores (docs/files.md, "CF forms"):

- a sweep of numbers in strictly increasing or decreasing order: its coordinate
  variable, as it is;
- a sweep of booleans: its coordinate variable as int8 0/1, a CF flag variable
  (``flag_values = 0, 1``, ``flag_meanings = "false true"``);
- any other sweep (entry names of a named sweep, text labels, numbers out of order): the
  coordinate variable ``NAME`` holds the entry's index 0, 1, ... and the auxiliary
  coordinate ``NAME_label`` (CF section 5, named in the ``coordinates`` attribute of the
  variables on that dimension) holds the values;
- every other boolean variable as a CF flag variable too; no ``_FillValue`` on a
  coordinate variable; ``layer_index`` declares its padding ``-1`` as ``_FillValue``.

:func:`to_cf` makes the file's form from the in-memory one; :func:`from_cf` reads either
back into the in-memory one, and files written before the CF forms (string and boolean
coordinate variables, ``layer_index`` without a declared fill) read the same.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

#: Suffix of the auxiliary coordinate that holds a sweep's values (``box_label``).
LABEL_SUFFIX = "_label"
#: ``flag_meanings`` of a boolean stored as a CF flag variable.
BOOLEAN_MEANINGS = "false true"
#: The padding of ``layer_index`` beyond a pack's particles.
LAYER_INDEX_FILL = -1


def _monotonic_numbers(values: np.ndarray) -> bool:
    """Whether ``values`` are (non-boolean) numbers in strictly monotonic order."""
    if values.dtype.kind not in "iuf" or not np.all(np.isfinite(values)):
        return False
    step = np.diff(values.astype(np.float64))
    return bool(np.all(step > 0) or np.all(step < 0))


def _as_flags(var: xr.Variable) -> xr.Variable:
    """A boolean variable as a CF flag variable: int8 0/1 with flag_values and
    flag_meanings (no private attribute)."""
    attrs = dict(var.attrs)
    attrs["flag_values"] = np.array([0, 1], dtype=np.int8)
    attrs["flag_meanings"] = BOOLEAN_MEANINGS
    attrs.pop("units", None)          # a flag variable has no units (CF 3.5)
    out = xr.Variable(var.dims, var.values.astype(np.int8), attrs)
    out.encoding = {k: v for k, v in var.encoding.items() if k not in ("dtype", "_FillValue")}
    return out


def _is_flags(var: xr.Variable) -> bool:
    flags = var.attrs.get("flag_values")
    return (var.attrs.get("flag_meanings") == BOOLEAN_MEANINGS and flags is not None
            and np.array_equal(np.asarray(flags).ravel(), [0, 1]))


def to_cf(ds: xr.Dataset) -> xr.Dataset:
    """The study dataset ``ds`` (as :func:`pypack.run_study` returns it) in the form its
    file stores (see the module's docstring); nothing is written."""
    out = ds.copy()
    sweeps = [d for d in ds.dims if d in ds.coords and d not in ("pack", "particle", "layer")]
    for name in sweeps:
        coord = ds[name].variable
        values = coord.values
        if values.dtype == bool:
            out = out.assign_coords({name: _as_flags(coord)})
        elif not _monotonic_numbers(values):
            label = name + LABEL_SUFFIX
            index = xr.Variable(name, np.arange(values.size, dtype=np.int64),
                                {"long_name": f"index of the {name} entry", "units": "1"})
            attrs = {"long_name": f"swept {name}: the value (or entry name) of each "
                                  f"{name} index"}
            if values.dtype.kind in "iuf":
                attrs["units"] = coord.attrs.get("units", "1")
            out = out.assign_coords({name: index, label: xr.Variable(name, values, attrs)})
    for name, var in list(out.variables.items()):
        if var.dtype == bool:
            out[name] = _as_flags(var)
    for name in out.coords:
        out[name].encoding["_FillValue"] = None
    if "layer_index" in out:
        attrs = dict(out["layer_index"].attrs)
        attrs.pop("_FillValue", None)
        out["layer_index"].attrs = attrs
        out["layer_index"].encoding["_FillValue"] = np.int32(LAYER_INDEX_FILL)
    return out


def from_cf(ds: xr.Dataset) -> xr.Dataset:
    """The study dataset as :func:`pypack.open_study` gives it, from the file's form
    (see the module's docstring) or from a file written before it: each sweep indexed by
    its values, booleans as bool, ``layer_index`` as int32 padded with -1."""
    out = ds
    for name, var in list(out.variables.items()):
        if _is_flags(var):
            attrs = {k: v for k, v in var.attrs.items()
                     if k not in ("flag_values", "flag_meanings")}
            if name in out.dims:           # a sweep's coordinate, as it was written
                attrs.setdefault("units", "1")
            replaced = xr.Variable(var.dims, var.values.astype(bool), attrs)
            replaced.encoding = var.encoding
            out = (out.assign_coords({name: replaced}) if name in out.coords
                   else out.assign({name: replaced}))
    for name in list(out.dims):
        label = name + LABEL_SUFFIX
        if label in out.coords and out[label].dims == (name,):
            values = out[label].values
            attrs = {"long_name": f"swept {name}", "units": "1"}
            out = out.drop_vars(label).assign_coords({name: (name, values, attrs)})
    if "layer_index" in out and out["layer_index"].dtype.kind == "f":
        var = out["layer_index"]
        attrs = dict(var.attrs)
        out["layer_index"] = var.fillna(LAYER_INDEX_FILL).astype(np.int32)
        out["layer_index"].attrs = attrs
    return out
