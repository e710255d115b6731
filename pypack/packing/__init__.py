"""One pack: Algorithm 1 (docs/model.md §1), its records and its cost.

:mod:`~pypack.packing.generate` (the layer loop), :mod:`~pypack.packing.layers` (RSA of
one layer), :mod:`~pypack.packing.active_zone` (which particles a stage moves),
:mod:`~pypack.packing.records` (:class:`Pack`), :mod:`~pypack.packing.estimate` (the cost
of a run, from the scene, and the guard).
"""
