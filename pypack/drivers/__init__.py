"""Drivers shared by tests, workflows and the benchmark.

:mod:`pypack.drivers.collision` runs head-on two-body collisions and measures their
contact time and restitution; :mod:`pypack.drivers.checks` holds the brute-force
checks of a state or a pack (total energy with the Hertz elastic term, pair overlaps,
the correct-pack test); :mod:`pypack.drivers.beds` builds settled beds.
"""
