"""The Python side of the compiled core ``pypack._core``, its only caller.

Split by job: :mod:`.settle` runs a settling stage (the parameter arrays, Ctrl-C while the
core runs), :mod:`.rsa` places layers by random sequential addition, :mod:`.neighbours`
lists neighbour pairs, :mod:`.status` turns the core's status codes into exceptions and
:mod:`.convert` checks and converts the arrays the core takes.
"""

from __future__ import annotations

from .neighbours import neighbour_pairs
from .rsa import container, layer_target, rng_state, rsa_layer, rsa_place, saturation_message
from .settle import simulate, stage_end_energy
from .status import Status, raise_for_status

__all__ = [
    "Status", "container", "layer_target", "neighbour_pairs", "raise_for_status", "rng_state",
    "rsa_layer", "rsa_place", "saturation_message", "simulate", "stage_end_energy",
]
