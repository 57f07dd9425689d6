"""Reading a spec: YAML or JSON text (a file or a request body) to a validated ExperimentSpec.

Every path that reads a spec goes through here (``umevo run``, ``umevo demo``, ``umevo submit``
and ``POST /experiments/validate``), so each refuses the same texts with the same words. The
text is parsed with a safe YAML loader that also refuses anchors and aliases (a few bytes of
aliases can stand for a structure billions of nodes large) and nesting deeper than
:data:`MAX_DEPTH`; JSON that YAML cannot read (tab-indented, say) is read as JSON. What goes
wrong is a :class:`SpecError`: each problem as an :class:`ErrorItem` (the API's 422 items), and
:meth:`SpecError.render` for a terminal, with the line of each field in the text.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError

from core.spec import ExperimentSpec
from server.specs.problems import ErrorItem, describe_validation_errors, field_path

#: Deepest nesting of mappings and lists a spec text may have (a spec needs about 6).
MAX_DEPTH = 32
FIX = "give the spec as one YAML or JSON mapping, e.g. 'name: run\\nga: {generations: 10}'"


class SpecError(Exception):
    """A spec text that cannot be used, with every problem found and where it is."""

    kind = "spec"  # what the text was meant to be, in the messages

    def __init__(
        self,
        source: str,
        items: Sequence[ErrorItem],
        *,
        text: str | None = None,
        position: tuple[int, int] | None = None,
        lines: Mapping[str, int] | None = None,
    ) -> None:
        super().__init__(items[0].message)
        self.source = source
        self.items = list(items)
        self.text = text
        self.position = position  # (line, column), 1-based, of a syntax error
        self.lines = dict(lines or {})  # dotted field -> its line in the text

    def render(self) -> str:
        """The problems as a person reads them in a terminal: no traceback, no links."""
        if len(self.items) == 1 and self.items[0].field is None:
            item = self.items[0]
            if not item.fix or not item.message.endswith(f"; {item.fix}"):
                return "\n".join([item.message, *self._excerpt()])
            problem = item.message.removesuffix(f"; {item.fix}")
            return "\n".join([problem, *self._excerpt(), f"  fix: {item.fix}"])
        count = len(self.items)
        out = [f"{self.source} is not a valid {self.kind} ({count} problem{'s' * (count > 1)}):"]
        located = [(self._line_of(item.field), item) for item in self.items]
        for line, item in sorted(located, key=lambda pair: pair[0] or 1 << 30):
            out.append(f"  {'' if line is None else f'line {line}: '}{item.message}")
            if item.fix and item.fix not in item.message:
                out.append(f"    fix: {item.fix}")
        return "\n".join(out)

    def _line_of(self, name: str | None) -> int | None:
        while name:
            if name in self.lines:
                return self.lines[name]
            cut = max(name.rfind("."), name.rfind("["))
            name = name[:cut] if cut > 0 else None
        return None

    def _excerpt(self) -> list[str]:
        if self.text is None or self.position is None:
            return []
        line, column = self.position
        rows = self.text.splitlines()
        if line > len(rows) and rows:  # the text ended early: point after its last line
            line, column = len(rows), len(rows[-1]) + 1
        if not 1 <= line <= len(rows):
            return []
        gutter = f"{line:>5} | "
        return [gutter + rows[line - 1], " " * (len(gutter) + column - 1) + "^"]


@dataclass(frozen=True)
class LoadedSpec:
    """A validated spec and the mapping it was read from (what a submission sends)."""

    spec: ExperimentSpec
    data: dict[str, Any]
    lines: dict[str, int] = field(default_factory=dict)


def load_spec_file(path: Path) -> LoadedSpec:
    """Read and validate the spec file at ``path``; :class:`SpecError` saying what is wrong."""
    return load_spec_text(_read(path), str(path))


def read_spec_file(path: Path) -> dict[str, Any]:
    """The mapping in the spec file at ``path``, parsed but not validated (a client sending it
    leaves that to the server); :class:`SpecError` if it is missing or not YAML/JSON."""
    return parse_spec_text(_read(path), str(path))[1]


def _read(path: Path) -> bytes:
    source = str(path)
    if not path.is_file():
        raise _error(
            source,
            f"{source} is a folder, not a spec file"
            if path.is_dir()
            else f"no spec file at {source}",
            "give the path of a YAML or JSON spec file, e.g. examples/demo.yaml",
        )
    try:
        body = path.read_bytes()
    except OSError as exc:
        raise _error(
            source, f"{source} cannot be read ({exc.strerror})", "check its permissions"
        ) from None
    return body


def load_spec_text(body: bytes | str, source: str = "the body") -> LoadedSpec:
    """Parse and validate a spec text; ``source`` names it in messages (a path, "the body")."""
    text, data, lines = parse_spec_text(body, source)
    bad = _non_finite(data)
    if bad:
        errors = [
            {"type": "finite_number", "loc": path, "msg": "not finite", "input": value}
            for path, value in bad
        ]
        raise SpecError(source, describe_validation_errors(errors), text=text, lines=lines)
    try:
        spec = ExperimentSpec.model_validate(data)
    except ValidationError as exc:
        items = describe_validation_errors(exc.errors(), ExperimentSpec)
        raise SpecError(source, items, text=text, lines=lines) from None
    return LoadedSpec(spec=spec, data=data, lines=lines)


def parse_spec_text(
    body: bytes | str, source: str = "the body"
) -> tuple[str, dict[str, Any], dict[str, int]]:
    """The text, the mapping it holds and each field's line; :class:`SpecError` if unusable."""
    if isinstance(body, bytes):
        try:
            text = body.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise _error(source, f"{source} is not UTF-8 text (byte {exc.start})") from None
    else:
        text = body
    if not text.strip():
        raise _error(source, f"{source} is empty")
    try:
        data, lines = _load_yaml(text)
    except yaml.YAMLError as exc:
        data, lines = _load_json_instead(text, source, exc), {}
    if data is None:
        raise _error(source, f"{source} holds no spec, only comments or null")
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a {type(data).__name__}"
        raise _error(source, f"{source} is {kind}, not a mapping of spec fields")
    return text, data, lines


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

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        # YAML itself says keys are unique, but PyYAML keeps the last of two silently: a spec
        # with `generations` twice would run with whichever came second.
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                if isinstance(key, str) and key in seen:
                    raise ConstructorError(
                        "while reading a mapping",
                        node.start_mark,
                        f"the key {key!r} appears twice (first at line {seen[key].line + 1}); "
                        "keep one of them",
                        key_node.start_mark,
                    )
                seen[key] = key_node.start_mark
        mapping: dict[Any, Any] = super().construct_mapping(node, deep=deep)
        return mapping


_SpecLoader.add_constructor("tag:yaml.org,2002:int", _SpecLoader.construct_yaml_int)


def _load_yaml(text: str) -> tuple[Any, dict[str, int]]:
    loader = None
    try:
        loader = _SpecLoader(text)  # it refuses unprintable characters as soon as it is built
        node = loader.get_single_node()
        if node is None:
            return None, {}
        return loader.construct_document(node), _lines_of(node)
    finally:
        if loader is not None:
            loader.dispose()


def _lines_of(node: yaml.Node, parts: tuple[str | int, ...] = ()) -> dict[str, int]:
    """Each field's dotted path -> the 1-based line its key (or list item) starts on."""
    lines: dict[str, int] = {}
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode):
                path = (*parts, str(key.value))
                lines[field_path(path) or ""] = key.start_mark.line + 1
                lines.update(_lines_of(value, path))
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            path = (*parts, index)
            lines[field_path(path) or ""] = item.start_mark.line + 1
            lines.update(_lines_of(item, path))
    return lines


def _load_json_instead(text: str, source: str, yaml_error: yaml.YAMLError) -> Any:
    """JSON that YAML refused (JSON may be indented with tabs); else the YAML error, placed."""
    syntax = isinstance(yaml_error, yaml.scanner.ScannerError | yaml.parser.ParserError)
    if syntax and text.lstrip().startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            where = (exc.lineno, exc.colno)
            raise _syntax_error(source, text, where, exc.msg) from None
        except ValueError as exc:  # an integer past Python's digit limit
            raise _error(source, f"{source} is not usable JSON: {exc}") from None
        except RecursionError:
            raise _error(source, f"{source} nests deeper than {MAX_DEPTH} levels") from None
        if _deeper_than(data, MAX_DEPTH):
            raise _error(source, f"{source} nests deeper than {MAX_DEPTH} levels")
        return data
    mark = getattr(yaml_error, "problem_mark", None)
    problem = getattr(yaml_error, "problem", None) or str(yaml_error)
    context, context_mark = (
        getattr(yaml_error, "context", None),
        getattr(yaml_error, "context_mark", None),
    )
    if context and context_mark is not None:
        problem += f" ({context} at line {context_mark.line + 1}, column {context_mark.column + 1})"
    if mark is None:
        raise _error(source, f"{source} is not valid YAML or JSON: {problem}") from None
    raise _syntax_error(source, text, (mark.line + 1, mark.column + 1), problem) from None


def _syntax_error(source: str, text: str, where: tuple[int, int], problem: str) -> SpecError:
    line, column = where
    message = f"{source} is not valid YAML or JSON at line {line}, column {column}: {problem}"
    fix = "correct the text there; a spec is one YAML or JSON mapping of its fields"
    item = ErrorItem(
        field=None, message=f"{message}; {fix}", value={"line": line, "column": column}, fix=fix
    )
    return SpecError(source, [item], text=text, position=where)


def _error(source: str, problem: str, fix: str = FIX) -> SpecError:
    """A problem with the text as a whole (``problem`` names its source)."""
    return SpecError(source, [ErrorItem(field=None, message=f"{problem}; {fix}", fix=fix)])


def _deeper_than(value: Any, limit: int) -> bool:
    if limit < 0:
        return True
    if isinstance(value, dict):
        return any(_deeper_than(v, limit - 1) for v in value.values())
    if isinstance(value, list):
        return any(_deeper_than(v, limit - 1) for v in value)
    return False


_Found = list[tuple[tuple[str | int, ...], float]]


def _non_finite(value: Any, path: tuple[str | int, ...] = ()) -> _Found:
    if isinstance(value, float) and not math.isfinite(value):
        return [(path, value)]
    if isinstance(value, dict):
        return [f for k, v in value.items() for f in _non_finite(v, (*path, str(k)))]
    if isinstance(value, list):
        return [f for i, v in enumerate(value) for f in _non_finite(v, (*path, i))]
    return []
