"""Demonstrations: the in-memory type and its subsampling (:mod:`continuous.demos.dataset`:
:class:`Demonstrations`, ``subsample_demos``, ``save_demos``), the ``demos.npz`` file format,
its validated loader and the shipped data (:mod:`continuous.demos.files`: ``load_demos``,
``shipped_demos_path``, ``demo_fingerprints``), replay files of seeds and actions
(:mod:`continuous.demos.replay`), Minari conversion (:mod:`continuous.demos.minari`) and the
command line ``python -m continuous.demos`` (:mod:`continuous.demos.__main__`).

The names users import from ``continuous.demos`` (``from continuous.demos import load_demos,
Demonstrations``) are re-exported here; the project's own code imports them from their modules.
"""

from continuous.demos.dataset import (
    Demonstrations,
    DemoSubsample,
    check_demo_subsample,
    save_demos,
    subsample_demos,
    subsample_offsets,
)
from continuous.demos.files import (
    DATA_DIR,
    DEMO_SEED,
    SHIP_LIMIT,
    demo_fingerprints,
    expert_demos,
    load_demos,
    save_export_demos,
    shipped_demos_path,
)
from continuous.demos.minari import demos_from_minari, demos_to_minari

__all__ = [
    "DATA_DIR",
    "DEMO_SEED",
    "SHIP_LIMIT",
    "DemoSubsample",
    "Demonstrations",
    "check_demo_subsample",
    "demo_fingerprints",
    "demos_from_minari",
    "demos_to_minari",
    "expert_demos",
    "load_demos",
    "save_demos",
    "save_export_demos",
    "shipped_demos_path",
    "subsample_demos",
    "subsample_offsets",
]
