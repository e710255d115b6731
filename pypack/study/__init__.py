"""Studies: sweeps of scene keys, many packs per cell, one ensemble file.

:mod:`~pypack.study.sweeps` (the sweeps and cells), :mod:`~pypack.study.plan` (the study
TOML, its cells, the tasks), :mod:`~pypack.study.run` (:func:`run_study`: triage,
running, combining), :mod:`~pypack.study.executors` (serial and process-pool runners,
stop signals), :mod:`~pypack.study.dask_executor` (a Dask cluster),
:mod:`~pypack.study.parts` (one durable file per finished pack),
:mod:`~pypack.study.coordinates` (the sweeps' coordinates, checked storable),
:mod:`~pypack.study.ensemble` (the combine into one netCDF ensemble, its summary),
:mod:`~pypack.study.cells` (one pack out of a study: :func:`cell_pack`),
:mod:`~pypack.study.report` (tables and figures), :mod:`~pypack.study.resume` (the
command that resumes).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:
    from .cells import cell_pack
    from .ensemble import summary
    from .parts import parts_dir
    from .plan import Study
    from .run import available_cores, open_study, run_study
    from .sweeps import Cell, Sweep

#: Public name -> its module; imported when first used, so that a light module of the
#: study (``pypack.study.resume``) imports none of the heavy ones.
_LAZY = {
    "Cell": ".sweeps", "Study": ".plan", "Sweep": ".sweeps", "available_cores": ".run",
    "cell_pack": ".cells", "open_study": ".run", "parts_dir": ".parts",
    "run_study": ".run", "summary": ".ensemble",
}

__all__ = ["Cell", "Study", "Sweep", "available_cores", "cell_pack", "open_study",
           "parts_dir", "run_study", "summary"]
__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
