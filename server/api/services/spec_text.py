"""Checking a spec sent as YAML or JSON text (``POST /experiments/validate``).

The text is parsed with a safe YAML loader that also refuses anchors and aliases (a few bytes
of aliases can stand for a structure billions of nodes large) and nesting deeper than
:data:`MAX_DEPTH`, then validated exactly as ``POST /experiments`` validates its JSON body:
the spec model, finite numbers, and the server's limits. Nothing is stored.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import yaml
from pydantic import ValidationError
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError

from core.spec import ExperimentSpec
from server.api.schemas import SpecCheckOut
from server.api.services.experiments import check_server_limits
from server.errors import InvalidRequest, describe_validation_errors
from server.settings import Settings

#: Deepest nesting of mappings and lists a spec text may have (a spec needs about 6).
MAX_DEPTH = 32
_FIX = "send the spec as one YAML or JSON mapping, e.g. 'name: run\\nga: {generations: 10}'"


class _SpecLoader(yaml.SafeLoader):
    """``yaml.safe_load`` without aliases and with bounded nesting."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise ComposerError(
                None,
                None,
                "aliases (*name) are not accepted; write the repeated values out",
                event.start_mark,
            )
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ComposerError(
                    None,
                    None,
                    f"the text nests deeper than {MAX_DEPTH} levels",
                    self.peek_event().start_mark,
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node: Any) -> int:
        # Python refuses to convert integers past its digit limit with a bare ValueError.
        limit = sys.get_int_max_str_digits()
        digits = sum(ch.isdigit() for ch in str(node.value))
        if limit and digits > limit:
            raise ConstructorError(
                None,
                None,
                f"an integer of {digits} digits, above the {limit} digits any field could accept",
                node.start_mark,
            )
        value: int = super().construct_yaml_int(node)
        return value


_SpecLoader.add_constructor("tag:yaml.org,2002:int", _SpecLoader.construct_yaml_int)


def parse_spec_text(body: bytes) -> Any:
    """The YAML (or JSON) document in body; :class:`InvalidRequest` naming the line if bad."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidRequest(
            f"the body is not UTF-8 text (byte {exc.start}); {_FIX}", fix=_FIX
        ) from exc
    if not text.strip():
        raise InvalidRequest(f"the body is empty; {_FIX}", fix=_FIX)
    loader = None
    try:
        loader = _SpecLoader(text)  # it refuses unprintable characters as soon as it is built
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise InvalidRequest(
            f"the body is not valid YAML or JSON{where}: {problem}; {_FIX}",
            value=None if mark is None else {"line": mark.line + 1, "column": mark.column + 1},
            fix=_FIX,
        ) from exc
    finally:
        if loader is not None:
            loader.dispose()


_Found = list[tuple[tuple[str | int, ...], float]]


def _non_finite(value: Any, path: tuple[str | int, ...] = ()) -> _Found:
    if isinstance(value, float) and not math.isfinite(value):
        return [(path, value)]
    if isinstance(value, dict):
        return [f for k, v in value.items() for f in _non_finite(v, (*path, str(k)))]
    if isinstance(value, list):
        return [f for i, v in enumerate(value) for f in _non_finite(v, (*path, i))]
    return []


def check_spec_text(body: bytes, settings: Settings) -> SpecCheckOut:
    """Validate a spec text as ``POST /experiments`` would; the spec with defaults filled in."""
    data = parse_spec_text(body)
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a {type(data).__name__}"
        raise InvalidRequest(f"the spec is {kind}, not a mapping of fields; {_FIX}", fix=_FIX)
    bad = _non_finite(data)
    if bad:
        errors = [
            {"type": "finite_number", "loc": path, "msg": "not finite", "input": value}
            for path, value in bad
        ]
        items = describe_validation_errors(errors)
        raise InvalidRequest(items[0].message, items=items)
    try:
        spec = ExperimentSpec.model_validate(data)
    except ValidationError as exc:
        items = describe_validation_errors(exc.errors())
        raise InvalidRequest(items[0].message, items=items) from exc
    check_server_limits(spec, settings)
    return SpecCheckOut(spec=spec.model_dump(mode="json"), robot_steps=spec.robot_steps())
