"""Reference checks for tests and workflows, in the manner of ``numpy.testing``.

:mod:`~pypack.testing.checks`: brute-force checks of a state or a pack (energy with the
Hertz elastic term, pair overlaps, the correct-pack test);
:mod:`~pypack.testing.collision`: head-on two-body collisions, their contact time and
restitution. Not imported by the library.
"""
