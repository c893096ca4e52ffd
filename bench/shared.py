"""Where the benchmarks find the real data: ``$V2V_SHARED``, else ``shared`` beside the repo
(the same rule as the tests' ``tests/conftest.py``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if sys.path[0] != str(ROOT):  # run as a script: the packages come before bench/ (whose
    sys.path.insert(0, str(ROOT))  # predictor.py would shadow the predictor package)


def shared_dir() -> Path:
    """The shared data folder (it may not exist)."""
    env = os.environ.get("V2V_SHARED")
    return Path(env) if env else ROOT.parent / "shared"
