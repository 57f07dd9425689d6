"""CMA-ES's state between generations, explicit and serialisable bit for bit.

The strategy of the `cma` package is an object graph; what of it carries from one generation
to the next (the mean, the step size, the evolution paths, the covariance, the counters) is
named in `STRATEGY_FIELDS` and stored as numbers and arrays, never pickled. A strategy rebuilt
from them asks and tells exactly what the unbroken strategy would (tested generation after
generation against one `CMAEvolutionStrategy` run without a break).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from core.ga.algorithm import MAX_SEED, StopReason
from core.ga.algorithm import _decode as decode_array
from core.ga.algorithm import _encode as encode_array
from core.ga.config import MAX_GENES
from core.ga.operators import FloatArray

CMA_STATE_FORMAT = "umevo.cma.state/1"

#: (object path below the strategy, attribute) of everything a generation hands to the next.
#: "sp" holds the strategy parameters; "sm" is the sampler: it holds C, B, D of full CMA-ES
#: and nothing under sep-CMA, whose diagonal lives in "sigma_vec".
STRATEGY_FIELDS: tuple[tuple[str, str], ...] = (
    ("", "mean"),
    ("", "mean_old"),
    ("", "mean_after_tell"),
    ("", "pc"),
    ("", "pc2"),
    ("", "sigma"),
    ("", "_sigma_old"),
    ("", "countiter"),
    ("", "countevals"),
    ("", "itereigenupdated"),
    ("", "_isotropic_mean_shift"),
    ("", "_isotropic_mean_shift_iteration"),
    ("adapt_sigma", "ps"),
    ("adapt_sigma", "delta"),
    ("adapt_sigma", "_last_multiplier"),
    ("adapt_sigma", "_ps_updated_iteration"),
    ("adapt_sigma", "is_initialized"),
    ("sigma_vec", "scaling"),
    ("sigma_vec", "is_identity"),
    ("sp", "weights"),  # recombination weights: the negative ones are set by the first tell
    ("sm", "C"),
    ("sm", "B"),
    ("sm", "D"),
    ("sm", "count_eigen"),
    ("sm", "count_tell"),
    ("sm", "last_update"),
)

Value = int | float | np.float64 | bool | None | FloatArray


def encode_value(value: Any, name: str) -> Any:
    """A JSON-safe form of one strategy value: numbers as they are, arrays as base64."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int | np.integer):
        return {"int": int(value)}
    if isinstance(value, np.floating):  # kept apart from float: numpy's scalar arithmetic
        return {"float64": encode_array(np.array([value], dtype=np.float64))}
    if isinstance(value, float):
        return {"float": encode_array(np.array([value], dtype=np.float64))}
    array = np.asarray(value)
    if array.dtype.kind not in "fi":
        raise ValueError(f"CMA state {name} is {array.dtype}, not a number array")
    encoded: dict[str, Any] = {"array": encode_array(np.asarray(array, dtype=np.float64))}
    if array.ndim > 1 and array.flags.f_contiguous and not array.flags.c_contiguous:
        # Kept in Fortran order (eigenvectors, say): BLAS rounds a product by layout.
        encoded["order"] = "F"
    return encoded


def decode_value(data: Any, name: str) -> Value:
    """The value `encode_value` wrote, bit for bit; ValueError if malformed."""
    if data is None or isinstance(data, bool):
        return data
    if not isinstance(data, Mapping) or not 1 <= len(data) <= 2:
        raise ValueError(
            f"CMA state {name} must be null, a boolean or one of int/float/float64/array"
        )
    data = dict(data)
    order = data.pop("order", "C")
    if order not in ("C", "F") or len(data) != 1:
        raise ValueError(f"CMA state {name} order must be 'F' beside an array, not {order!r}")
    ((kind, raw),) = data.items()
    if kind == "int":
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ValueError(f"CMA state {name} int must be an integer, not {raw!r}")
        return raw
    if kind in ("float", "float64", "array"):
        array = decode_array(raw, name)
        if array is None:
            raise ValueError(f"CMA state {name} {kind} must not be null")
        if kind != "array":
            if array.shape != (1,):
                raise ValueError(f"CMA state {name} {kind} must hold one number")
            return float(array[0]) if kind == "float" else np.float64(array[0])
        if order == "F":
            array = np.asfortranarray(array)
        array.flags.writeable = False
        return array
    raise ValueError(f"CMA state {name} kind {kind!r} is not int, float, float64 or array")


def _frozen(array: Any, name: str, n: int) -> FloatArray:
    out = np.array(array, dtype=np.float64, copy=True)
    if out.shape != (n,) or not np.all(np.isfinite(out)):
        raise ValueError(f"CMAState.{name} must be {n} finite numbers, got shape {out.shape}")
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class CMAState:
    """Everything CMA-ES needs between generations (see the module docstring).

    `generation` is the generation that `ask` produces next; `x0` the initial mean (drawn
    from the spec's seed); `strategy` the `STRATEGY_FIELDS` values after the last tell
    (empty before generation 0 is told); `best_*` the best chromosome seen in any generation
    (first one on ties), as in `GAState`."""

    seed: int
    generation: int
    n_genes: int
    x0: FloatArray
    cma_version: str
    strategy: Mapping[str, Value] = field(default_factory=dict)
    best_chromosome: FloatArray | None = None
    best_fitness: float | None = None
    best_generation: int | None = None
    stopped: bool = False
    stop_reason: StopReason | None = None

    def __post_init__(self) -> None:
        for name in ("seed", "generation", "n_genes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"CMAState.{name}={value!r} must be an integer")
            object.__setattr__(self, name, int(value))
        if not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f"CMAState.seed={self.seed} must be in [0, 2**63 - 1]")
        if self.generation < 0:
            raise ValueError(f"CMAState.generation={self.generation} must be >= 0")
        if not 1 <= self.n_genes <= MAX_GENES:
            raise ValueError(f"CMAState.n_genes={self.n_genes} must be in [1, {MAX_GENES}]")
        object.__setattr__(self, "x0", _frozen(self.x0, "x0", self.n_genes))
        known = {f"{path}.{name}" if path else name for path, name in STRATEGY_FIELDS}
        unknown = set(self.strategy) - known
        if unknown:
            raise ValueError(f"CMAState.strategy holds unknown fields {sorted(unknown)}")
        if (self.generation > 0) != bool(self.strategy):
            raise ValueError("CMAState.strategy is empty exactly before generation 0 is told")
        object.__setattr__(self, "strategy", dict(self.strategy))
        best = (self.best_chromosome, self.best_fitness, self.best_generation)
        if any(v is None for v in best) and not all(v is None for v in best):
            raise ValueError("CMAState.best_chromosome, best_fitness, best_generation go together")
        if self.best_chromosome is not None and self.best_fitness is not None:
            chromosome = _frozen(self.best_chromosome, "best_chromosome", self.n_genes)
            object.__setattr__(self, "best_chromosome", chromosome)
            fitness = float(self.best_fitness)
            if not np.isfinite(fitness):
                raise ValueError(f"CMAState.best_fitness={fitness} must be finite")
            object.__setattr__(self, "best_fitness", fitness)
        if self.stop_reason is not None:
            object.__setattr__(self, "stop_reason", StopReason(self.stop_reason))
        if bool(self.stopped) != (self.stop_reason is not None):
            raise ValueError("CMAState.stopped must be True exactly when stop_reason is set")

    def __eq__(self, other: object) -> bool:
        """Bit-exact equality of every field (arrays compared byte for byte)."""
        return isinstance(other, CMAState) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-safe dict; arrays are base64 of their little-endian float64 bytes."""
        return {
            "format": CMA_STATE_FORMAT,
            "seed": self.seed,
            "generation": self.generation,
            "n_genes": self.n_genes,
            "x0": encode_array(self.x0),
            "cma_version": self.cma_version,
            "strategy": {k: encode_value(v, k) for k, v in sorted(self.strategy.items())},
            "best_chromosome": encode_array(self.best_chromosome),
            "best_fitness": self.best_fitness,
            "best_generation": self.best_generation,
            "stopped": self.stopped,
            "stop_reason": None if self.stop_reason is None else self.stop_reason.value,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CMAState:
        """Rebuild a state written by `to_dict`, bit for bit; ValueError if it is malformed."""
        if data.get("format") != CMA_STATE_FORMAT:
            raise ValueError(
                f"CMA state format {data.get('format')!r} is not {CMA_STATE_FORMAT!r}; "
                "it was written by an incompatible version of umevo"
            )
        expected = set(cls.__dataclass_fields__) | {"format"}
        if set(data) != expected:
            raise ValueError(
                f"CMA state keys differ from the expected ones: missing "
                f"{sorted(expected - set(data))}, unexpected {sorted(set(data) - expected)}"
            )
        strategy = data["strategy"]
        if not isinstance(strategy, Mapping):
            raise ValueError("CMA state strategy must be a mapping of field to value")
        best_fitness = data["best_fitness"]
        if best_fitness is not None and (
            isinstance(best_fitness, bool) or not isinstance(best_fitness, int | float)
        ):
            raise ValueError(f"CMA state best_fitness={best_fitness!r} must be a number or null")
        if not isinstance(data["stopped"], bool):
            raise ValueError(f"CMA state stopped={data['stopped']!r} must be a boolean")
        if not isinstance(data["cma_version"], str):
            raise ValueError("CMA state cma_version must be a string")
        best_generation = data["best_generation"]
        if best_generation is not None and (
            isinstance(best_generation, bool) or not isinstance(best_generation, int)
        ):
            raise ValueError(f"CMA state best_generation={best_generation!r} must be an integer")
        try:
            stop_reason = None if data["stop_reason"] is None else StopReason(data["stop_reason"])
        except ValueError:
            raise ValueError(
                f"CMA state stop_reason={data['stop_reason']!r} is not one of "
                f"{[r.value for r in StopReason]} or null"
            ) from None
        x0 = decode_array(data["x0"], "x0")
        if x0 is None:
            raise ValueError("CMA state x0 must not be null")
        return cls(
            seed=data["seed"],
            generation=data["generation"],
            n_genes=data["n_genes"],
            x0=x0,
            cma_version=data["cma_version"],
            strategy={str(k): decode_value(v, str(k)) for k, v in strategy.items()},
            best_chromosome=decode_array(data["best_chromosome"], "best_chromosome"),
            best_fitness=None if best_fitness is None else float(best_fitness),
            best_generation=best_generation,
            stopped=data["stopped"],
            stop_reason=stop_reason,
        )
