"""A function planted jobs name as a callback: if it ever runs, it leaves a file behind."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

MARKER_DIR_ENV = "UMEVO_TEST_MARKER_DIR"


def touch_marker(*args: Any, **kwargs: Any) -> None:
    (Path(os.environ[MARKER_DIR_ENV]) / "callback-ran").touch()
