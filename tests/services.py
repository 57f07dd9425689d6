"""The one rule for tests whose service (Postgres, Redis, a tool) is missing: skip with the
reason locally, fail under CI=true, where a missing service must never pass as a skip."""

from __future__ import annotations

import os
from typing import NoReturn

import pytest


def service_missing(reason: str) -> NoReturn:
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason}. CI=true, so this test must run, not skip.")
    pytest.skip(reason)
