"""The benchmark (``pypack bench``), its settled beds, and this build's measured speed.

Not imported by the library: the library takes a measured speed as a number.
"""
