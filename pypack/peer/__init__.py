"""LAMMPS as the settling engine of a pack: the scene's law and container in LAMMPS's
commands (``law``), the optional modules it needs (``runtime``), and the stages it
settles on one or more MPI ranks (``stages``; docs/model.md §7)."""
