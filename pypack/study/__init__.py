"""Studies: sweeps of scene keys, many packs per cell, one ensemble file.

:mod:`~pypack.study.plan` (the study TOML, its sweeps and cells, the tasks),
:mod:`~pypack.study.run` (:func:`run_study`: triage, running, combining),
:mod:`~pypack.study.executors` (serial and process-pool runners, stop signals),
:mod:`~pypack.study.dask_executor` (a Dask cluster), :mod:`~pypack.study.parts` (one
durable file per finished pack), :mod:`~pypack.study.ensemble` (the combine into one
netCDF ensemble, reading it back), :mod:`~pypack.study.report` (tables and figures),
:mod:`~pypack.study.resume` (the command that resumes).
"""

from .plan import Cell, Study, Sweep

__all__ = ["Cell", "Study", "Sweep"]
