"""Every path of the project, derived from the repository root in one place."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(os.environ.get("BCFREPL_ROOT", Path(__file__).resolve().parents[1]))
DATA = ROOT / "data"  #: tracked inputs: parameter sets, named gaits, sample logs and clips
CACHE = Path(os.environ.get("BCFREPL_CACHE", DATA / "cache"))  #: computed results keyed by input hash (untracked)
FIGURES = Path(os.environ.get("BCFREPL_FIGURES", ROOT / "figures"))  #: figures and tables (generated)
#: wall-clock timings of the notebooks' runs (training times): they differ from run to run, so
#: they stay out of the result tables (``make verify`` compares those byte for byte)
TIMINGS = FIGURES / "timings"
BUILD = Path(os.environ.get("BCFREPL_BUILD", ROOT / "build"))  #: executed notebooks, the report (generated)
NOTEBOOKS = ROOT / "notebooks"  #: jupytext sources of the notebook suite


def ensure(*dirs: Path) -> None:
    for d in dirs:
        d.mkdir(parents=True, exist_ok=True)
