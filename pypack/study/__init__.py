"""Studies: sweeps of scene keys, many packs per cell, one ensemble file.

:mod:`~pypack.study.sweeps` (the sweeps and cells), :mod:`~pypack.study.plan` (the study
TOML, its cells, the tasks), :mod:`~pypack.study.run` (:func:`run_study`: triage,
running, combining), :mod:`~pypack.study.executors` (serial and process-pool runners,
stop signals), :mod:`~pypack.study.dask_executor` (a Dask cluster),
:mod:`~pypack.study.parts` (one durable file per finished pack),
:mod:`~pypack.study.coordinates` (the sweeps' coordinates, checked storable),
:mod:`~pypack.study.ensemble` (the combine into one netCDF ensemble, reading a cell),
:mod:`~pypack.study.report` (tables and figures), :mod:`~pypack.study.resume` (the
command that resumes).
"""

from .ensemble import cell_pack, summary
from .parts import parts_dir
from .plan import Study, plan
from .run import available_cores, open_study, run_study
from .sweeps import Cell, Sweep

__all__ = ["Cell", "Study", "Sweep", "available_cores", "cell_pack", "open_study",
           "parts_dir", "plan", "run_study", "summary"]
