"""Where the examples write their files: a folder of the system's temporary directory (or
$TACTILE_GRASP_OUT), never the repository."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def out_dir() -> Path:
    base = os.environ.get("TACTILE_GRASP_OUT") or tempfile.gettempdir()
    path = Path(base) / "tactile-grasp-examples"
    path.mkdir(parents=True, exist_ok=True)
    return path
