"""Sweeps: one spec with a ``sweep`` section that expands to a grid of experiments.

::

    name: sigma-degree
    ga: {population_size: 20, generations: 30}
    sweep:
      grid:                       # every combination of these values ...
        ga.mutation_sigma: [0.05, 0.2]
        organiser.degree: [1, 2]
      seeds: [1, 2, 3]            # ... times every seed (default: the spec's seed)

is 2 x 2 x 3 = 12 experiments, in grid order (the first field varies slowest, the seed
fastest). Every grid field is checked against the spec model, every expanded spec is
validated as a single one would be, and the grid's size is bounded
(``UMEVO_MAX_SWEEP_EXPERIMENTS``). What is wrong is a :class:`~server.specs.load.SpecError`
naming the field, the value and the fix, like a spec's. ``umevo sweep`` and ``POST /sweeps``
both read sweeps here.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from core.spec import MAX_SEED, ExperimentSpec
from server.specs.load import SpecError, _read, parse_spec_text
from server.specs.problems import (
    ErrorItem,
    _alternatives,
    _is_model,
    describe_validation_errors,
    short_repr,
)

#: Hard bounds, whatever the server's setting: values per grid field, fields, seeds.
MAX_VALUES = 1_000
MAX_FIELDS = 16
MAX_SEEDS = 1_000
NAME_CHARS = 120  # ExperimentSpec.name's limit
_SECTION_KEYS = ("grid", "seeds")
_GENERATED = {
    "seed": "list the seeds in sweep.seeds instead",
    "name": "each experiment's name is made from the sweep's name and its configuration",
}


class SweepError(SpecError):
    """A sweep text that cannot be used."""

    kind = "sweep"


@dataclass(frozen=True)
class SweepPoint:
    """One experiment of a sweep: its configuration (grid field -> value), seed and spec."""

    position: int
    configuration: dict[str, Any]
    seed: int
    spec: ExperimentSpec


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base spec (the file without ``sweep``), its grid, its seeds and
    every experiment it expands to."""

    name: str
    base: dict[str, Any]
    grid: dict[str, list[Any]]
    seeds: tuple[int, ...]
    points: tuple[SweepPoint, ...]

    @property
    def definition(self) -> dict[str, Any]:
        """What is stored with the group: the base spec and the sweep section."""
        return {"spec": self.base, "sweep": {"grid": self.grid, "seeds": list(self.seeds)}}

    @property
    def digest(self) -> str:
        """A hex digest of what the sweep is (its name, base spec, grid and seeds; not how the
        file spells them): the same sweep file, the same digest."""
        text = json.dumps({"name": self.name, **self.definition}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def configurations(self) -> int:
        return len(self.points) // max(1, len(self.seeds))

    def robot_steps(self) -> int:
        return sum(point.spec.robot_steps() for point in self.points)


def load_sweep_file(path: Path, max_experiments: int) -> Sweep:
    """Read and validate the sweep file at ``path``."""
    return load_sweep_text(_read(path), str(path), max_experiments)


def load_sweep_text(body: bytes | str, source: str, max_experiments: int) -> Sweep:
    _, data, lines = parse_spec_text(body, source)
    try:
        return sweep_of(data, max_experiments, source)
    except SpecError as exc:
        raise SweepError(source, exc.items, lines=lines) from None


def sweep_of(data: Mapping[str, Any], max_experiments: int, source: str = "the body") -> Sweep:
    """The sweep a mapping (a spec with a ``sweep`` section) describes, validated."""
    base = {key: value for key, value in data.items() if key != "sweep"}
    section = data.get("sweep")
    if not isinstance(section, Mapping):
        fix = (
            "add a section 'sweep: {grid: {ga.mutation_sigma: [0.05, 0.2]}, seeds: [1, 2, 3]}' "
            "(a single experiment is 'umevo submit' or 'POST /experiments')"
        )
        shown = "has no sweep section" if section is None else f"has sweep={short_repr(section)}"
        raise _problem(source, "sweep", f"{source} {shown}; {fix}", section, fix)
    grid = _grid(section, source)
    seeds = _seeds(section, base, source)
    count = math.prod(len(values) for values in grid.values()) * len(seeds)
    if count > max_experiments:
        sizes = " x ".join([*(f"{len(v)} ({k})" for k, v in grid.items()), f"{len(seeds)} (seeds)"])
        fix = (
            "use fewer values or seeds, or split it into several sweeps (the server's "
            "operator may raise UMEVO_MAX_SWEEP_EXPERIMENTS)"
        )
        raise _problem(
            source,
            "sweep",
            f"the sweep expands to {sizes} = {count} experiments, above the limit "
            f"{max_experiments}; {fix}",
            count,
            fix,
        )
    base_name = str(base.get("name", ExperimentSpec.model_fields["name"].default))
    points: list[SweepPoint] = []
    problems: dict[tuple[str | None, str], list[str]] = {}
    fields = list(grid)
    combinations = list(itertools.product(*grid.values()))
    for combination in combinations:
        configuration = dict(zip(fields, combination, strict=True))
        for seed in seeds:
            data_k = copy.deepcopy(base)
            for field, value in configuration.items():
                _set(data_k, field, copy.deepcopy(value))
            data_k["seed"] = seed
            data_k["name"] = experiment_name(base_name, configuration, seed)
            try:
                spec = ExperimentSpec.model_validate(data_k)
            except ValidationError as exc:
                for item in describe_validation_errors(exc.errors(), ExperimentSpec):
                    problems.setdefault((item.field, item.message), []).append(
                        describe_configuration(configuration)
                    )
                continue
            points.append(SweepPoint(len(points), configuration, seed, spec))
    if problems:
        total = len(combinations) * len(seeds)
        items = []
        for (name, problem), where in problems.items():
            if len(where) < total:
                problem = f"with {'; '.join(dict.fromkeys(where))}: {problem}"
            items.append(ErrorItem(field=name, message=problem))
        raise SweepError(source, items[:20])
    return Sweep(base_name, base, grid, seeds, tuple(points))


def experiment_name(base: str, configuration: Mapping[str, Any], seed: int) -> str:
    """'<sweep name> sigma=0.05 degree=1 seed 3', shortened to fit a spec's name."""
    leaves = [field.rsplit(".", 1)[-1] for field in configuration]
    unique = len(set(leaves)) == len(leaves)
    parts = [
        f"{leaf if unique else field}={_shown(value)}"
        for leaf, (field, value) in zip(leaves, configuration.items(), strict=True)
    ]
    name = " ".join([base, *parts, f"seed {seed}"])
    if len(name) <= NAME_CHARS:
        return name
    tail = " ".join([*parts, f"seed {seed}"])
    return (base[: max(1, NAME_CHARS - len(tail) - 1)] + " " + tail)[:NAME_CHARS]


def describe_configuration(configuration: Mapping[str, Any]) -> str:
    """'ga.mutation_sigma=0.05, organiser.degree=1' ('the spec as it is' for an empty grid)."""
    if not configuration:
        return "the spec as it is"
    return ", ".join(f"{field}={_shown(value)}" for field, value in configuration.items())


def _shown(value: Any) -> str:
    if isinstance(value, str):
        return value
    return json.dumps(value, separators=(",", ":"))


def _grid(section: Mapping[str, Any], source: str) -> dict[str, list[Any]]:
    unknown = [key for key in section if key not in _SECTION_KEYS]
    if unknown:
        fix = "a sweep section has grid (fields and their values) and seeds (a list)"
        key = unknown[0]
        raise _problem(
            source, f"sweep.{key}", f"sweep.{key} is not a sweep field; {fix}", None, fix
        )
    grid = section.get("grid") or {}
    if not isinstance(grid, Mapping):
        fix = "give sweep.grid as a mapping of dotted spec fields to lists of values"
        raise _problem(source, "sweep.grid", f"sweep.grid={short_repr(grid)}; {fix}", grid, fix)
    if len(grid) > MAX_FIELDS:
        fix = f"sweep over at most {MAX_FIELDS} fields"
        raise _problem(source, "sweep.grid", f"sweep.grid has {len(grid)} fields; {fix}", None, fix)
    items: list[ErrorItem] = []
    out: dict[str, list[Any]] = {}
    for field, values in grid.items():
        where = f"sweep.grid.{field}"
        problem = _field_problem(str(field))
        if problem is None:
            problem = _values_problem(values)
        if problem is not None:
            message, fix = problem
            items.append(
                ErrorItem(field=where, message=f"{where}: {message}; {fix}", fix=fix, value=None)
            )
            continue
        out[str(field)] = list(values)
    nested = [(a, b) for a in out for b in out if a != b and b.startswith(f"{a}.")]
    for outer, inner in nested:
        fix = f"sweep either {outer} whole or {inner}, not both"
        items.append(
            ErrorItem(
                field=f"sweep.grid.{inner}",
                message=f"sweep.grid sets {inner} inside {outer}, which it also sets; {fix}",
                fix=fix,
            )
        )
    if items:
        raise SweepError(source, items)
    return out


def _field_problem(field: str) -> tuple[str, str] | None:
    """What is wrong with a grid field's dotted path in the spec model, or None."""
    if field in _GENERATED:
        return f"{field} cannot be swept", _GENERATED[field]
    current: Any = ExperimentSpec
    walked: list[str] = []
    for part in field.split("."):
        models = [alt for alt in _alternatives(current) if _is_model(alt)]
        if not models:
            return (
                f"{'.'.join(walked)} is a value, not a section, so it has no field {part!r}",
                f"sweep {'.'.join(walked)} itself",
            )
        model = models[0]
        if part not in model.model_fields:
            known = list(model.model_fields)
            close = difflib.get_close_matches(part, known, n=1)
            here = ".".join(walked) or "the spec"
            hint = f"did you mean {'.'.join([*walked, close[0]])}?" if close else ""
            return (
                f"{part!r} is not a field of {here}",
                hint or f"the fields of {here} are {', '.join(known)}",
            )
        current = model.model_fields[part].annotation
        walked.append(part)
    return None


def _values_problem(values: Any) -> tuple[str, str] | None:
    if not isinstance(values, list) or not values:
        return (
            f"{short_repr(values)} is not a non-empty list of values",
            "give the values to try as a list, e.g. [0.05, 0.1]",
        )
    if len(values) > MAX_VALUES:
        return f"{len(values)} values, above {MAX_VALUES}", f"give at most {MAX_VALUES}"
    texts = [json.dumps(value, sort_keys=True) for value in values]
    if len(set(texts)) < len(texts):
        twice = next(t for t in texts if texts.count(t) > 1)
        return f"the value {twice} is listed twice", "list each value once"
    return None


def _seeds(section: Mapping[str, Any], base: Mapping[str, Any], source: str) -> tuple[int, ...]:
    seeds = section.get("seeds")
    if seeds is None:
        seed = base.get("seed", 0)
        return (seed,) if isinstance(seed, int) and not isinstance(seed, bool) else (0,)
    fix = f"give sweep.seeds as a list of distinct integers in 0..{MAX_SEED}, e.g. [1, 2, 3]"
    ok = (
        isinstance(seeds, list)
        and 0 < len(seeds) <= MAX_SEEDS
        and all(
            isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= MAX_SEED for s in seeds
        )
        and len(set(seeds)) == len(seeds)
    )
    if not ok:
        raise _problem(
            source,
            "sweep.seeds",
            f"sweep.seeds={short_repr(seeds)} is not usable; {fix}",
            seeds,
            fix,
        )
    return tuple(seeds)


def _set(data: dict[str, Any], field: str, value: Any) -> None:
    *sections, leaf = field.split(".")
    current = data
    for part in sections:
        inner = current.get(part)
        if not isinstance(inner, dict):
            inner = {}  # absent or null: the section's defaults, with this field set
            current[part] = inner
        current = inner
    current[leaf] = value


def _problem(source: str, field: str, message: str, value: Any, fix: str) -> SpecError:
    return SweepError(source, [ErrorItem(field=field, message=message, value=value, fix=fix)])


def grid_fields(definition: Mapping[str, Any]) -> list[str]:
    """The grid fields of a stored group definition, in order."""
    sweep = definition.get("sweep") if isinstance(definition, Mapping) else None
    grid = sweep.get("grid") if isinstance(sweep, Mapping) else None
    return list(grid) if isinstance(grid, Mapping) else []


def configurations_of(points: Sequence[SweepPoint]) -> list[dict[str, Any]]:
    """The distinct configurations of the points, in grid order."""
    seen: dict[str, dict[str, Any]] = {}
    for point in points:
        seen.setdefault(json.dumps(point.configuration, sort_keys=True), point.configuration)
    return list(seen.values())
