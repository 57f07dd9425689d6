"""What the client reads back, shaped for analysis: generation statistics as numpy arrays
(and a pandas DataFrame), the best organiser with its readable polynomials."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from server.client.errors import MissingDependency

#: The per-generation columns of ``GET /experiments/{id}/generations`` (the DataFrame's
#: order; a field the server adds later follows them).
GENERATION_COLUMNS = (
    "generation",
    "seed",
    "status",
    "size",
    "evaluations",
    "best",
    "mean",
    "min",
    "std",
    "started_at",
    "finished_at",
    "wall_s",
)
#: The fitness percentiles of a complete generation (its ``quantiles``): p0 = min, p100 = best.
PERCENTILES = ("p0", "p10", "p25", "p50", "p75", "p90", "p100")


def _floats(items: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    return np.array(
        [np.nan if item[key] is None else item[key] for item in items], dtype=np.float64
    )


@dataclass(frozen=True)
class History:
    """Fitness statistics per completed generation, one array element per generation.

    ``generation`` (int64) numbers them; ``best``, ``mean``, ``min``, ``std`` (float64) are the
    population's fitness statistics; ``quantiles`` (float64, one row per generation, one
    column per :data:`PERCENTILES`: p0 ... p100; NaN where the server stored none);
    ``evaluations`` (int64) and ``wall_s`` (float64).
    """

    generation: np.ndarray
    best: np.ndarray
    mean: np.ndarray
    min: np.ndarray
    std: np.ndarray
    quantiles: np.ndarray
    evaluations: np.ndarray
    wall_s: np.ndarray
    items: list[dict[str, Any]] = field(repr=False)  # every generation as the API gave it

    @classmethod
    def of(cls, items: Sequence[Mapping[str, Any]]) -> History:
        done = sorted(
            (dict(item) for item in items if item["status"] == "complete"),
            key=lambda item: int(item["generation"]),
        )
        return cls(
            generation=np.array([item["generation"] for item in done], dtype=np.int64),
            best=_floats(done, "best"),
            mean=_floats(done, "mean"),
            min=_floats(done, "min"),
            std=_floats(done, "std"),
            quantiles=np.array(
                [_percentiles(item.get("quantiles")) for item in done], dtype=np.float64
            ).reshape(len(done), len(PERCENTILES)),
            evaluations=np.array([item["evaluations"] for item in done], dtype=np.int64),
            wall_s=_floats(done, "wall_s"),
            items=done,
        )

    def __len__(self) -> int:
        return len(self.generation)

    def to_dataframe(self) -> Any:
        """A ``pandas.DataFrame`` of every column the API gives, indexed by generation."""
        return dataframe(self.items)


def _percentiles(quantiles: Mapping[str, float] | None) -> list[float]:
    if not quantiles:
        return [np.nan] * len(PERCENTILES)
    return [quantiles.get(name, np.nan) for name in PERCENTILES]


def dataframe(items: Sequence[Mapping[str, Any]]) -> Any:
    """``items`` (generations as the API gives them) as a DataFrame indexed by generation;
    ``quantiles`` spread into the columns p0 ... p100."""
    pandas = import_pandas()
    rows = []
    for item in items:
        row = {key: value for key, value in item.items() if key != "quantiles"}
        if "quantiles" in item:
            row |= dict(zip(PERCENTILES, _percentiles(item["quantiles"]), strict=True))
        rows.append(row)
    extra = [key for row in rows for key in row if key not in GENERATION_COLUMNS]
    frame = pandas.DataFrame(rows, columns=[*GENERATION_COLUMNS, *dict.fromkeys(extra)])
    for column in ("started_at", "finished_at"):
        frame[column] = pandas.to_datetime(frame[column], utc=True)
    return frame.set_index("generation")


def import_pandas() -> Any:
    """pandas, imported now (it is optional: the client works without it)."""
    try:
        import pandas
    except ImportError as exc:
        raise MissingDependency(
            "reading generations as a DataFrame needs pandas, which is not installed; "
            "run 'pip install pandas' (or use .history(), which gives numpy arrays)"
        ) from exc
    return pandas


@dataclass(frozen=True)
class Organiser:
    """The best individual of an experiment: its genes, fitness and readable polynomials.

    ``utilities`` maps each behaviour to its utility polynomial (eq. 8) as text,
    ``abstract_variables`` each utility behaviour to x(t) (eq. 9); ``layout`` is the genome
    layout the genes follow. ``str(organiser)`` prints the polynomials.
    """

    experiment_id: str
    fitness: float
    generation: int
    index: int
    chromosome: np.ndarray
    copy_fitness: np.ndarray
    termination: Any
    behaviour_share: Any
    utilities: dict[str, str]
    abstract_variables: dict[str, str]
    layout: dict[str, Any] = field(repr=False)

    @classmethod
    def of(cls, experiment_id: str, best: Mapping[str, Any]) -> Organiser:
        return cls(
            experiment_id=experiment_id,
            fitness=float(best["fitness"]),
            generation=int(best["generation"]),
            index=int(best["index"]),
            chromosome=np.array(best["chromosome"], dtype=np.float64),
            copy_fitness=np.array(best["copy_fitness"] or [], dtype=np.float64),
            termination=best["termination"],
            behaviour_share=best["behaviour_share"],
            utilities=dict(best["utilities"]),
            abstract_variables=dict(best["abstract_variables"]),
            layout=dict(best["layout"]),
        )

    def __str__(self) -> str:
        lines = [
            f"best of {self.experiment_id}: fitness {self.fitness:.3f} "
            f"(generation {self.generation}, individual {self.index}, "
            f"{self.chromosome.size} genes)",
            *(f"  {text}" for text in self.utilities.values()),
            *(f"  {text}" for text in self.abstract_variables.values()),
        ]
        return "\n".join(lines)
