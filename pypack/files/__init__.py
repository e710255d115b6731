"""Files on disk: the pack file's netCDF schema, durable writes and output locks.

:mod:`~pypack.files.schema` (the pack and ensemble layout, reading with checks),
:mod:`~pypack.files.durable` (temporary file, fsync, atomic rename, output checks),
:mod:`~pypack.files.locks` (one writer per output).
"""
