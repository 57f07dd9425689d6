"""A batch's results as arrays: what a worker sends instead of one JSON object per individual.

`ResultArrays` carries one base64 string of little-endian bytes with its shape (rows, copies,
behaviours): fitness (rows x f8), each copy's fitness (rows x copies x f8), the behaviour
shares (rows x behaviours x f8), each copy's termination step (rows x copies x i4) and its
termination code (rows x copies x u1, `core.sim.env.TERMINATION_NAMES`), in that order. The
coordinator decodes it with one ``frombuffer`` per column and checks it vectorised
(`server.execution.validate`), where the list form cost a JSON value, a pydantic model and
a Python check per individual. Exact: floats keep every bit.

`Columns` is the decoded form both message forms give (`BatchResult.columns`).
"""

from __future__ import annotations

import base64
import binascii
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ModelWrapValidatorHandler,
    PrivateAttr,
    model_validator,
)

from core.sim.env import TERMINATION_NAMES

MAX_BATCH_ROWS = 10_000
MAX_COPIES = 64  # EvaluationSpec.copies bound
MAX_BEHAVIOURS = 64

#: Termination names by code, as the arrays carry them.
TERMINATION_CODES: tuple[str, ...] = tuple(
    TERMINATION_NAMES[code] for code in range(len(TERMINATION_NAMES))
)
assert set(TERMINATION_CODES) == set(TERMINATION_NAMES.values())
_CODE_OF = {name: code for code, name in enumerate(TERMINATION_CODES)}

_F8, _I4, _U1 = np.dtype("<f8"), np.dtype("<i4"), np.dtype("u1")


def row_bytes(copies: int, behaviours: int) -> int:
    """Bytes of one individual in the arrays' layout."""
    return 8 + 8 * copies + 8 * behaviours + 4 * copies + copies


_MAX_DATA_LENGTH = 4 * (MAX_BATCH_ROWS * row_bytes(MAX_COPIES, MAX_BEHAVIOURS) + 2) // 3 + 4


@dataclass(frozen=True)
class Columns:
    """A batch's results as read-only arrays, one row per individual, in order."""

    fitness: np.ndarray  # (rows,) float64
    copy_fitness: np.ndarray  # (rows, copies) float64
    behaviour_share: np.ndarray  # (rows, behaviours) float64
    termination_step: np.ndarray  # (rows, copies) int32 (-1: still running)
    termination: np.ndarray  # (rows, copies) uint8 codes into TERMINATION_CODES

    @property
    def rows(self) -> int:
        return int(self.fitness.shape[0])

    def termination_names(self) -> list[list[str]]:
        """Each row's termination names (a code without a name is left as its number)."""
        names = [TERMINATION_CODES[c] if c < len(TERMINATION_CODES) else str(c) for c in range(256)]
        return [[names[c] for c in row] for row in self.termination.tolist()]

    @classmethod
    def of_lists(cls, individuals: list[Any]) -> Columns:
        """From `IndividualResult`s (the list form), whose shapes are checked to agree by
        the caller; a name outside TERMINATION_CODES gets code 255."""
        return cls(
            fitness=_frozen(np.array([r.fitness for r in individuals], dtype=np.float64)),
            copy_fitness=_frozen(np.array([r.copy_fitness for r in individuals], dtype=np.float64)),
            behaviour_share=_frozen(
                np.array([r.behaviour_share for r in individuals], dtype=np.float64)
            ),
            termination_step=_frozen(
                np.array([r.termination_step for r in individuals], dtype=np.int64)
            ),
            termination=_frozen(
                np.array(
                    [[_CODE_OF.get(n, 255) for n in r.termination] for r in individuals],
                    dtype=np.uint8,
                )
            ),
        )


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


class _Decoded:
    """A cache of `ResultArrays.data` decoded; never part of a message's equality."""

    __slots__ = ("columns",)

    def __init__(self) -> None:
        self.columns: Columns | None = None

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Decoded)

    __hash__ = object.__hash__


class ResultArrays(BaseModel):
    """One batch's results as base64 of their little-endian bytes (see the module)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    rows: int = Field(ge=1, le=MAX_BATCH_ROWS)
    copies: int = Field(ge=1, le=MAX_COPIES)
    behaviours: int = Field(ge=1, le=MAX_BEHAVIOURS)
    data: str = Field(max_length=_MAX_DATA_LENGTH)
    _decoded: _Decoded = PrivateAttr(default_factory=lambda: _Decoded())

    @model_validator(mode="wrap")
    @classmethod
    def _consistent(
        cls, data: Any, handler: ModelWrapValidatorHandler[ResultArrays]
    ) -> ResultArrays:
        if isinstance(data, ResultArrays):
            return data
        arrays = handler(data)
        arrays._decoded.columns = arrays._decode()
        return arrays

    def _decode(self) -> Columns:
        try:
            raw = base64.b64decode(self.data, validate=True)
        except (binascii.Error, ValueError):
            raise ValueError("arrays.data is not valid base64") from None
        r, c, k = self.rows, self.copies, self.behaviours
        expected = r * row_bytes(c, k)
        if len(raw) != expected:
            raise ValueError(
                f"arrays.data holds {len(raw)} bytes; {r} rows of {c} copies and {k} "
                f"behaviours take {expected}"
            )
        at = 0

        def take(dtype: np.dtype[Any], count: int, shape: tuple[int, ...]) -> np.ndarray:
            nonlocal at
            array = np.frombuffer(raw, dtype=dtype, count=count, offset=at).reshape(shape)
            at += dtype.itemsize * count
            return array

        fitness = take(_F8, r, (r,))
        copy_fitness = take(_F8, r * c, (r, c))
        shares = take(_F8, r * k, (r, k))
        steps = take(_I4, r * c, (r, c))
        codes = take(_U1, r * c, (r, c))
        for name, values in (
            ("fitness", fitness),
            ("copy_fitness", copy_fitness),
            ("behaviour_share", shares),
        ):
            if not np.isfinite(values).all():
                raise ValueError(f"arrays.{name} must be finite (no NaN or infinity)")
        return Columns(fitness, copy_fitness, shares, steps, codes)

    def columns(self) -> Columns:
        columns = self._decoded.columns
        if columns is None:
            columns = self._decoded.columns = self._decode()
        return columns

    @classmethod
    def encode(
        cls,
        fitness: np.ndarray,
        copy_fitness: np.ndarray,
        behaviour_share: np.ndarray,
        termination_step: np.ndarray,
        termination: np.ndarray,
    ) -> dict[str, Any]:
        """The JSON value of the arrays (what a worker sends), from the evaluation's arrays:
        fitness (B,), copy fitness (B, C), shares (B, K), steps and codes (B, C). ValueError
        if a float is not finite: such a result is never sent."""
        for name, values in (
            ("fitness", fitness),
            ("copy_fitness", copy_fitness),
            ("behaviour_share", behaviour_share),
        ):
            if not np.isfinite(values).all():
                raise ValueError(
                    f"the batch's {name} holds NaN or infinity: a result must be finite"
                )
        rows, copies = np.shape(copy_fitness)
        behaviours = np.shape(behaviour_share)[1]
        raw = b"".join(
            (
                np.ascontiguousarray(fitness, dtype=_F8).tobytes(),
                np.ascontiguousarray(copy_fitness, dtype=_F8).tobytes(),
                np.ascontiguousarray(behaviour_share, dtype=_F8).tobytes(),
                np.ascontiguousarray(termination_step, dtype=_I4).tobytes(),
                np.ascontiguousarray(termination, dtype=_U1).tobytes(),
            )
        )
        return {
            "rows": int(rows),
            "copies": int(copies),
            "behaviours": int(behaviours),
            "data": base64.b64encode(raw).decode("ascii"),
        }
