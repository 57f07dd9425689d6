"""Pydantic's validation errors as problems a person can act on: field, value, bound and fix.

One :class:`ErrorItem` per error, used alike by the API (each item of a 422 body) and the CLI
(each line of ``umevo run``'s or ``umevo submit``'s refusal). Every message names the dotted
field (``ga.population_size``), the value given and what is allowed, and ends with the fix; an
unknown field is matched against the model's field names at its level ("did you mean
`population_size`?"). Nothing here quotes pydantic's own text or its web links.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import types
from collections.abc import Mapping, Sequence
from typing import Any, Union, get_args, get_origin

from pydantic import BaseModel, Field

_MAX_VALUE_CHARS = 200
_FIELD_PREFIX = re.compile(r"^([A-Za-z_][\w.\[\]]*)=")
_LOCATIONS = ("body", "query", "path", "header", "cookie")


class ErrorItem(BaseModel):
    """One problem: which field, what was sent, what is wrong and how to fix it."""

    field: str | None = Field(description="dotted path of the offending field, if any")
    message: str = Field(description="what is wrong, naming the field, the value and the bound")
    value: Any = Field(default=None, description="the value sent (omitted when large)")
    fix: str | None = Field(default=None, description="what to do instead")


def describe_validation_errors(
    errors: Sequence[Mapping[str, Any]], model: type[BaseModel] | None = None
) -> list[ErrorItem]:
    """One :class:`ErrorItem` per pydantic error, naming the field, value, bound and fix.

    ``model`` is the model the errors' locations start from: with it, an unknown field is
    answered with the closest field name at its level.
    """
    return [_describe(error, model) for error in errors]


def field_path(loc: Sequence[Any]) -> str | None:
    """A pydantic location as a dotted path: ``("body", "ga", "elitism")`` -> ``ga.elitism``."""
    text = ""
    for part in _spec_parts(loc):
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text or None


def _spec_parts(loc: Sequence[Any]) -> list[Any]:
    parts = list(loc)
    if parts and parts[0] in _LOCATIONS:
        parts = parts[1:]
    return parts


def _describe(error: Mapping[str, Any], model: type[BaseModel] | None) -> ErrorItem:
    kind = str(error.get("type", ""))
    value = error.get("input")
    loc = error.get("loc", ())
    field = field_path(loc)
    if kind == "value_error":
        # Core validators already write "field=value problem; fix": keep their words, name
        # the most specific field they mention and offer the part after "; " as the fix.
        message = str(error.get("msg", "")).removeprefix("Value error, ")
        match = _FIELD_PREFIX.match(message)
        if match and (field is None or match.group(1).startswith(field)):
            field = match.group(1)
        elif field and not message.startswith(field):
            message = f"{field}: {message}"
        fix = message.partition("; ")[2] or None
        return ErrorItem(field=field, message=message, value=json_safe(value), fix=fix)
    if kind == "json_invalid":
        ctx = error.get("ctx") or {}
        position = tuple(loc)[-1:] or ("?",)
        problem = f"the body is not valid JSON ({ctx.get('error', 'decode error')} at "
        problem += f"position {position[0]})"
        fix = "send the spec as one JSON object with Content-Type: application/json"
        return ErrorItem(field=None, message=f"{problem}; {fix}", value=None, fix=fix)
    if kind == "extra_forbidden":
        return _unknown_field(field or "the body", value, _spec_parts(loc), model)
    problem, fix = _problem_and_fix(kind, field or "the body", value, error)
    return ErrorItem(field=field, message=f"{problem}; {fix}", value=json_safe(value), fix=fix)


def _unknown_field(
    name: str, value: Any, parts: list[Any], model: type[BaseModel] | None
) -> ErrorItem:
    shown = f"{name}={short_repr(value)}"
    known = None if model is None else fields_at(model, parts[:-1])
    parent = field_path(parts[:-1])
    where = f"the fields of {parent}" if parent else "the spec's fields"
    if known:
        close = difflib.get_close_matches(str(parts[-1]), known, n=1)
        if close:
            right = f"{parent}.{close[0]}" if parent else close[0]
            return ErrorItem(
                field=name,
                message=f"{shown} is not a spec field; did you mean `{close[0]}`?",
                value=json_safe(value),
                fix=f"rename {name} to {right}",
            )
        fix = f"remove {name}; {where} are {', '.join(known)}"
    else:
        fix = f"remove {name}; /openapi.json lists the ExperimentSpec fields"
    return ErrorItem(
        field=name, message=f"{shown} is not a spec field; {fix}", value=json_safe(value), fix=fix
    )


def fields_at(model: type[BaseModel], parts: Sequence[Any]) -> list[str] | None:
    """The field names of the model found at ``parts`` inside ``model`` (None if none is)."""
    current: Any = model
    for part in parts:
        current = _step(current, part)
        if current is None:
            return None
    for candidate in _alternatives(current):
        if _is_model(candidate):
            return list(candidate.model_fields)
    return None


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _alternatives(annotation: Any) -> list[Any]:
    """The types an annotation may hold: the members of a union, else itself."""
    if get_origin(annotation) in (Union, types.UnionType):
        return [alt for arg in get_args(annotation) for alt in _alternatives(arg)]
    return [annotation]


def _step(annotation: Any, part: Any) -> Any:
    for candidate in _alternatives(annotation):
        if isinstance(part, str):
            if _is_model(candidate) and part in candidate.model_fields:
                return candidate.model_fields[part].annotation
        elif get_origin(candidate) in (list, tuple):
            items = [arg for arg in get_args(candidate) if arg is not Ellipsis]
            if len(items) == 1:
                return items[0]
            if isinstance(part, int) and 0 <= part < len(items):
                return items[part]
    return None


def _problem_and_fix(kind: str, name: str, value: Any, error: Mapping[str, Any]) -> tuple[str, str]:
    ctx: Mapping[str, Any] = error.get("ctx") or {}
    shown = f"{name}={short_repr(value)}"
    if kind in ("greater_than_equal", "greater_than", "less_than_equal", "less_than"):
        return _bound_message(kind, shown, value, ctx)
    if kind in ("string_too_short", "string_too_long", "too_short", "too_long"):
        return _length_message(kind, shown, name, ctx)
    if kind == "finite_number":
        return f"{shown} is not a finite number", "give a finite number (no NaN or Infinity)"
    if kind == "missing":
        return f"{name} is required but missing", f"add {name}"
    if kind in ("literal_error", "enum"):
        return f"{shown} is not one of {ctx.get('expected')}", f"use {ctx.get('expected')}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return (
            f"{name} must be a JSON object, not {_json_type(value)}",
            f"send {name} as a mapping of its fields",
        )
    wanted = {
        "int_parsing": "a whole number",
        "int_type": "a whole number",
        "int_from_float": "a whole number",
        "float_parsing": "a number",
        "float_type": "a number",
        "bool_parsing": "true or false",
        "bool_type": "true or false",
        "string_type": "a string",
        "list_type": "a JSON array",
        "tuple_type": "a JSON array",
    }.get(kind)
    if wanted is not None:
        return f"{shown} is not {wanted}", f"give {name} as {wanted}"
    return f"{shown}: {error.get('msg', 'invalid')}", "see the schema in /openapi.json"


def _bound_message(kind: str, shown: str, value: Any, ctx: Mapping[str, Any]) -> tuple[str, str]:
    if isinstance(value, float) and not math.isfinite(value):
        return f"{shown} is not a finite number", "give a finite number"
    if kind == "greater_than_equal":
        bound = ctx.get("ge")
        return f"{shown} is below the minimum {bound}", f"raise it to at least {bound}"
    if kind == "greater_than":
        bound = ctx.get("gt")
        return f"{shown} must be greater than {bound}", f"raise it above {bound}"
    if kind == "less_than_equal":
        bound = ctx.get("le")
        return f"{shown} exceeds the limit {bound}", f"lower it to at most {bound}"
    bound = ctx.get("lt")
    return f"{shown} must be less than {bound}", f"lower it below {bound}"


def _length_message(kind: str, shown: str, name: str, ctx: Mapping[str, Any]) -> tuple[str, str]:
    unit = "characters" if kind.startswith("string") else "items"
    if kind.endswith("too_short"):
        bound = ctx.get("min_length")
        return f"{shown} has fewer than {bound} {unit}", f"give {name} at least {bound} {unit}"
    bound = ctx.get("max_length")
    return f"{name} has more than {bound} {unit}", f"shorten {name} to at most {bound} {unit}"


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "an array"
    return type(value).__name__


def short_repr(value: Any) -> str:
    """``value`` as JSON text, at most a couple of hundred characters."""
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    else:
        try:
            text = json.dumps(value, allow_nan=False, default=repr)
        except ValueError:
            text = repr(value)
    return text if len(text) <= _MAX_VALUE_CHARS else text[: _MAX_VALUE_CHARS - 3] + "..."


def json_safe(value: Any) -> Any:
    """``value`` if it is small, finite JSON; a string for NaN/Infinity; None when too large."""
    if isinstance(value, float) and not math.isfinite(value):
        return short_repr(value)
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return short_repr(value)
    return value if len(text) <= _MAX_VALUE_CHARS else None
