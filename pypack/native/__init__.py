"""The Python side of the compiled core ``pypack._core``, its only caller.

Split by job: :mod:`.settle` runs a settling stage (the parameter arrays, Ctrl-C while the
core runs), :mod:`.rsa` places layers by random sequential addition, :mod:`.neighbours`
lists neighbour pairs, :mod:`.status` turns the core's status codes into exceptions and
:mod:`.convert` checks and converts the arrays the core takes, :mod:`.threads` sets how
many OpenMP threads run and how they wait.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names
from .threads import set_wait_policy

if TYPE_CHECKING:
    from .neighbours import neighbour_pairs
    from .rsa import container, layer_target, rng_state, rsa_layer, rsa_place, saturation_message
    from .settle import simulate, stage_end_energy
    from .status import Status, raise_for_status

# Every module of the package is imported after this one, and only they load the
# compiled core: its OpenMP runtime then reads the wait policy set here.
set_wait_policy()

_LAZY = {
    "neighbour_pairs": ".neighbours", "container": ".rsa", "layer_target": ".rsa",
    "rng_state": ".rsa", "rsa_layer": ".rsa", "rsa_place": ".rsa",
    "saturation_message": ".rsa", "simulate": ".settle", "stage_end_energy": ".settle",
    "Status": ".status", "raise_for_status": ".status",
}

__all__ = [
    "Status", "container", "layer_target", "neighbour_pairs", "raise_for_status", "rng_state",
    "rsa_layer", "rsa_place", "saturation_message", "simulate", "stage_end_energy",
]
__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
