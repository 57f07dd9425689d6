"""`ResultBatch`: a batch's results as arrays, handed to `Storage.record_results` as the
sequence of `EvaluationRecord` it is (any storage may read it one record at a time), which
`SqlStorage` stores without building a record per individual: its columns as bytes, its
termination and behaviour-share texts written directly in the canonical JSON
(`codec.to_json`) they would have been encoded to (a test holds the two equal).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import overload

import numpy as np

from server.storage.records import EvaluationRecord
from server.storage.result_codec import StoredResult

_F8 = np.dtype("<f8")


@dataclass(frozen=True, eq=False)
class ResultBatch(Sequence[EvaluationRecord]):
    """Individuals ``first_index``, ``first_index + 1``, ...: their fitness (B,), each copy's
    fitness (B, C), termination codes (B, C) into ``reasons`` with their steps (B, C), and
    the shares (B, K) of ``behaviours``. Stored as the records
    ``EvaluationRecord(index, fitness, copy_fitness, {"reason": [...], "step": [...]},
    {behaviour: share})`` would be."""

    first_index: int
    fitness: np.ndarray
    copy_fitness: np.ndarray
    termination: np.ndarray
    termination_step: np.ndarray
    behaviour_share: np.ndarray
    reasons: tuple[str, ...]
    behaviours: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.fitness.shape[0])

    @overload
    def __getitem__(self, i: int) -> EvaluationRecord: ...

    @overload
    def __getitem__(self, i: slice) -> Sequence[EvaluationRecord]: ...

    def __getitem__(self, i: int | slice) -> EvaluationRecord | Sequence[EvaluationRecord]:
        if isinstance(i, slice):
            return [self[k] for k in range(len(self))[i]]
        if not -len(self) <= i < len(self):
            raise IndexError(f"result {i} of a batch of {len(self)}")
        i %= len(self)
        codes = self.termination[i].tolist()
        return EvaluationRecord(
            index=self.first_index + i,
            fitness=float(self.fitness[i]),
            copy_fitness=np.asarray(self.copy_fitness[i], dtype=np.float64),
            termination={
                "reason": [self.reasons[c] for c in codes],
                "step": self.termination_step[i].tolist(),
            },
            behaviour_share=dict(
                zip(self.behaviours, self.behaviour_share[i].tolist(), strict=True)
            ),
        )

    def __iter__(self) -> Iterator[EvaluationRecord]:
        return (self[i] for i in range(len(self)))

    @cached_property
    def indices(self) -> np.ndarray:
        return np.arange(self.first_index, self.first_index + len(self))

    def stored(self) -> list[StoredResult]:
        """Each individual as the storage keeps it (`result_params` of the records)."""
        n, copies = self.copy_fitness.shape
        if n == 0:
            return []
        raw = np.ascontiguousarray(self.copy_fitness, dtype=_F8).tobytes()
        width = 8 * copies
        names = np.array([json.dumps(name) for name in self.reasons], dtype=object)
        order = sorted(range(len(self.behaviours)), key=lambda k: self.behaviours[k])
        keys = [json.dumps(self.behaviours[k]).replace("%", "%%") for k in order]
        # Both texts of every individual in one formatting: per individual, no Python but
        # the StoredResult. %r of a float is its repr, as canonical JSON writes it.
        template = (
            '{"reason":['
            + ",".join(["%s"] * copies)
            + '],"step":['
            + ",".join(["%d"] * copies)
            + "]}\n{"
            + ",".join([k + ":%r" for k in keys])
            + "}"
        )
        values = np.concatenate(
            (
                names[self.termination],
                self.termination_step.astype(object),
                self.behaviour_share[:, order].astype(np.float64).astype(object),
            ),
            axis=1,
        )
        lines = ("\n".join([template] * n) % tuple(values.ravel().tolist())).split("\n")
        fitness = self.fitness.tolist()
        first = self.first_index
        return [
            StoredResult(
                first + i,
                fitness[i],
                raw[i * width : (i + 1) * width],
                lines[2 * i],
                lines[2 * i + 1],
            )
            for i in range(n)
        ]
