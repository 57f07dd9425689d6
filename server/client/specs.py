"""A spec as the client sends it: a mapping, a pydantic model (``ExperimentSpec``) or the
path of a YAML or JSON file, checked only as far as sending needs; the server validates it."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from server import specs
from server.client.errors import SpecError
from server.specs.load import read_spec_file

SpecLike = Mapping[str, Any] | BaseModel | str | os.PathLike[str]


def spec_payload(spec: SpecLike) -> dict[str, Any]:
    """The JSON object to POST for ``spec``; a ``str`` is a file path, not YAML text."""
    if isinstance(spec, BaseModel):
        data: Any = spec.model_dump(mode="json")
    elif isinstance(spec, Mapping):
        data = dict(spec)
    elif isinstance(spec, str | os.PathLike):
        data = load_spec_file(Path(spec))
    else:
        raise SpecError(
            f"a spec is a dict, an ExperimentSpec or the path of a YAML/JSON file, not "
            f"{type(spec).__name__}"
        )
    _check_finite(data, "")
    return dict(data)


def load_spec_file(path: Path) -> dict[str, Any]:
    """A YAML or JSON spec file as a mapping (validated by the server, not here), read by the
    loader the CLI and the server use: a syntax error names the file, line and column."""
    try:
        return read_spec_file(path)
    except specs.SpecError as exc:
        raise SpecError(exc.render()) from None


def _check_finite(value: Any, where: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise SpecError(
            f"{where or 'the spec'} is {value}, which JSON cannot carry; use a finite number"
        )
    if isinstance(value, Mapping):
        for key, item in value.items():
            _check_finite(item, f"{where}.{key}" if where else str(key))
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _check_finite(item, f"{where}[{i}]")
