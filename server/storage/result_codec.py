"""The results stored by one write, for any set of a generation's individuals, as one
compressed byte string (a row of ``result_chunks``) instead of a row per individual.

Fitness and each copy's fitness stay float64 bit for bit; termination and behaviour share
stay the canonical JSON text the storage always kept (None for a value not given). Across
the individuals of a batch that text repeats its keys and names, which zlib removes.

Layout before compression (little-endian): count n (u32); indices (n x u32); fitness
(n x f8); number of copy values (n x i32, -1 for None); the copy values (f8); then the
termination texts and the behaviour-share texts, 2 n lines joined by newlines (canonical
JSON holds no raw newline; an empty line is None).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

_U4 = np.dtype("<u4")
_I4 = np.dtype("<i4")
_F8 = np.dtype("<f8")


@dataclass(frozen=True, slots=True)
class StoredResult:
    """One individual's stored result: the columns the storage encodes and decodes."""

    index: int
    fitness: float
    copy_fitness: bytes | None  # float64 little-endian
    termination: str | None  # canonical JSON
    behaviour_share: str | None  # canonical JSON


def encode(results: Sequence[StoredResult]) -> bytes:
    """One compressed byte string holding ``results`` (at least one)."""
    n = len(results)
    copies = [r.copy_fitness for r in results]
    lengths = np.array([-1 if c is None else len(c) // 8 for c in copies], dtype=_I4)
    texts = [r.termination or "" for r in results] + [r.behaviour_share or "" for r in results]
    payload = b"".join(
        (
            np.array([n], dtype=_U4).tobytes(),
            np.array([r.index for r in results], dtype=_U4).tobytes(),
            np.array([r.fitness for r in results], dtype=_F8).tobytes(),
            lengths.tobytes(),
            b"".join(c for c in copies if c is not None),
            "\n".join(texts).encode(),
        )
    )
    return zlib.compress(payload, 6)


def decode(data: bytes) -> list[StoredResult]:
    """The results ``encode`` was given, in the same order."""
    payload = zlib.decompress(data)
    n = int(np.frombuffer(payload, dtype=_U4, count=1)[0])
    at = 4
    indices = np.frombuffer(payload, dtype=_U4, count=n, offset=at).tolist()
    at += 4 * n
    fitness = np.frombuffer(payload, dtype=_F8, count=n, offset=at).tolist()
    at += 8 * n
    lengths = np.frombuffer(payload, dtype=_I4, count=n, offset=at).tolist()
    at += 4 * n
    copies: list[bytes | None] = []
    for length in lengths:
        if length < 0:
            copies.append(None)
        else:
            copies.append(payload[at : at + 8 * length])
            at += 8 * length
    lines = payload[at:].decode().split("\n")
    return [
        StoredResult(
            index=indices[i],
            fitness=fitness[i],
            copy_fitness=copies[i],
            termination=lines[i] or None,
            behaviour_share=lines[n + i] or None,
        )
        for i in range(n)
    ]
