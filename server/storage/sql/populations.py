"""A generation's chromosomes: one ``populations`` row each, coded against the generation
before it (``server.storage.population_codec``), read back through a chain from the last
keyframe and kept decoded in a small cache."""

from __future__ import annotations

import threading
import zlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from sqlalchemy import Connection, Table, and_, bindparam, func, select

from server.storage import population_codec
from server.storage.errors import Conflict, StorageError
from server.storage.models import Base
from server.storage.records import FloatArray

_POPULATIONS: Table = Base.metadata.tables["populations"]

#: Decoded populations kept per storage instance, by bytes of chromosomes.
CACHE_BYTES = 64 * 2**20

_LAST_KEYFRAME = (
    select(func.max(_POPULATIONS.c.generation))
    .where(
        _POPULATIONS.c.experiment_id == bindparam("b_experiment_id"),
        _POPULATIONS.c.generation <= bindparam("b_generation"),
        _POPULATIONS.c.reference.is_(None),
    )
    .scalar_subquery()
)
# The chain that decodes a generation: its last keyframe up to it, without the bytes.
_CHAIN = (
    select(_POPULATIONS.c.generation, _POPULATIONS.c.reference, _POPULATIONS.c.checksum)
    .where(
        _POPULATIONS.c.experiment_id == bindparam("b_experiment_id"),
        _POPULATIONS.c.generation <= bindparam("b_generation"),
        _POPULATIONS.c.generation >= func.coalesce(_LAST_KEYFRAME, 0),
    )
    .order_by(_POPULATIONS.c.generation)
)
_BYTES = (
    select(_POPULATIONS.c.generation, _POPULATIONS.c.data)
    .where(
        _POPULATIONS.c.experiment_id == bindparam("b_experiment_id"),
        and_(
            _POPULATIONS.c.generation > bindparam("b_after"),
            _POPULATIONS.c.generation <= bindparam("b_generation"),
        ),
    )
    .order_by(_POPULATIONS.c.generation)
)
_CHECKSUM = select(_POPULATIONS.c.checksum).where(
    _POPULATIONS.c.experiment_id == bindparam("b_experiment_id"),
    _POPULATIONS.c.generation == bindparam("b_generation"),
)


@dataclass(frozen=True, slots=True)
class EncodedPopulation:
    """A generation's chromosomes ready to insert; ``reference``/``reference_checksum`` name
    the stored generation it is coded against (None for a keyframe)."""

    chromosomes: FloatArray
    data: bytes
    checksum: int
    reference: int | None
    reference_checksum: int | None

    def row(self, experiment_id: str, generation: int) -> dict[str, object]:
        return {
            "experiment_id": experiment_id,
            "generation": generation,
            "reference": self.reference,
            "checksum": self.checksum,
            "data": self.data,
        }


def checksum_of(data: bytes) -> int:
    return zlib.crc32(data)


class PopulationCache:
    """Decoded populations by (experiment, generation, checksum): a stored population never
    changes under its checksum, so an entry is never stale, only evicted."""

    def __init__(self, max_bytes: int = CACHE_BYTES) -> None:
        self._entries: OrderedDict[tuple[str, int, int], FloatArray] = OrderedDict()
        self._bytes = 0
        self._max_bytes = max_bytes
        self._lock = threading.Lock()
        # Per experiment, the (generation, checksum) this instance stored last: the next
        # generation is coded against it without reading storage (checked when inserted).
        self._latest: dict[str, tuple[int, int]] = {}

    def stored(self, experiment_id: str, generation: int, checksum: int, array: FloatArray) -> None:
        """Keep a population this instance just committed, as the experiment's latest."""
        self.put(experiment_id, generation, checksum, array)
        with self._lock:
            self._latest[experiment_id] = (generation, checksum)

    def latest(self, experiment_id: str, generation: int) -> tuple[FloatArray, int] | None:
        """Generation ``generation``'s chromosomes and checksum if this instance stored them
        last for the experiment and still holds them; None: read them from storage. (Another
        process may have replaced them since: the insert that codes against them checks.)"""
        with self._lock:
            latest = self._latest.get(experiment_id)
        if latest is None or latest[0] != generation:
            return None
        array = self.get(experiment_id, generation, latest[1])
        return None if array is None else (array, latest[1])

    def forget_latest(self, experiment_id: str) -> None:
        with self._lock:
            self._latest.pop(experiment_id, None)

    def get(self, experiment_id: str, generation: int, checksum: int) -> FloatArray | None:
        key = (experiment_id, generation, checksum)
        with self._lock:
            array = self._entries.get(key)
            if array is not None:
                self._entries.move_to_end(key)
            return array

    def put(self, experiment_id: str, generation: int, checksum: int, array: FloatArray) -> None:
        if array.nbytes > self._max_bytes:
            return
        key = (experiment_id, generation, checksum)
        with self._lock:
            if key in self._entries:
                return
            self._entries[key] = array
            self._bytes += array.nbytes
            while self._bytes > self._max_bytes:
                _, evicted = self._entries.popitem(last=False)
                self._bytes -= evicted.nbytes


def frozen(array: npt.NDArray[np.float64]) -> FloatArray:
    out = np.ascontiguousarray(array, dtype=np.float64)
    out.flags.writeable = False
    return out


def read_population(
    connection: Connection, cache: PopulationCache, experiment_id: str, generation: int
) -> tuple[FloatArray, int] | None:
    """The generation's chromosomes and their checksum, or None if it has none stored."""
    key = {"b_experiment_id": experiment_id, "b_generation": generation}
    chain = connection.execute(_CHAIN, key).all()
    if not chain or chain[-1].generation != generation:
        return None
    # Decode from the newest generation of the chain already in the cache.
    start, array = 0, None
    for position in range(len(chain) - 1, -1, -1):
        link = chain[position]
        array = cache.get(experiment_id, link.generation, link.checksum)
        if array is not None:
            start = position + 1
            break
    if start == len(chain):
        assert array is not None
        return array, chain[-1].checksum
    held = chain[start - 1].generation if start else None
    blobs = connection.execute(_BYTES, {**key, "b_after": chain[start].generation - 1}).all()
    if [b.generation for b in blobs] != [link.generation for link in chain[start:]]:
        raise Conflict(f"generation {generation} of {experiment_id!r} changed while read; retry")
    for link, blob in zip(chain[start:], blobs, strict=True):
        if link.reference != held:
            raise StorageError(
                f"the stored chromosomes of generation {link.generation} of {experiment_id!r} "
                f"are coded against generation {link.reference}, not {held}: the database "
                "is damaged; restore it from a backup"
            )
        if checksum_of(blob.data) != link.checksum:
            raise StorageError(
                f"the stored chromosomes of generation {link.generation} of {experiment_id!r} "
                "fail their checksum: the database is damaged; restore it from a backup"
            )
        array = frozen(population_codec.decode(blob.data, array))
        cache.put(experiment_id, link.generation, link.checksum, array)
        held = link.generation
    assert array is not None
    return array, chain[-1].checksum


def stored_checksum(connection: Connection, experiment_id: str, generation: int) -> int | None:
    key = {"b_experiment_id": experiment_id, "b_generation": generation}
    return connection.execute(_CHECKSUM, key).scalar_one_or_none()


def encode_population(
    chromosomes: FloatArray,
    generation: int,
    reference: tuple[FloatArray, int] | None,
) -> EncodedPopulation:
    """The generation's row, coded against ``reference`` (the previous generation's
    chromosomes and checksum) unless it is a keyframe or there is none."""
    if population_codec.is_keyframe(generation) or reference is None:
        data = population_codec.encode(chromosomes, None)
        return EncodedPopulation(chromosomes, data, checksum_of(data), None, None)
    data = population_codec.encode(chromosomes, reference[0])
    return EncodedPopulation(chromosomes, data, checksum_of(data), generation - 1, reference[1])
