"""A generation's chromosomes as one compact, exactly reversible byte string.

Offspring of a GA share most genes with the population they were bred from: single-point
crossover copies two runs of a parent's genes, mutation changes a few. So a generation is
stored against the generation before it (its *reference*): for every gene, the row of the
reference whose gene at the same position has the same bits, or a marker saying the gene is
a *literal* whose 8 bytes follow. Each child's sources are a few long runs, stored as runs
and compressed: a few bytes per child; literals are stored raw (random mantissas do not
compress). A generation with no reference (a keyframe: the first one, and one in every
``KEYFRAME_INTERVAL`` so that reading any generation decodes a bounded chain) is all
literals. Decoding gives back every chromosome bit for bit, whatever produced it: nothing
here assumes how the GA breeds, only that equal bits are common.

Layout (little-endian): ``b"UP"``, format (u8), kind (u8: 0 keyframe, 1 coded), rows (u32),
genes (u32), length of the packed runs (u32); a keyframe then holds its genes as float64, a
coded generation the zlib-compressed runs of its source matrix (per child the number of runs,
then each run's first gene and source row, -1 for literals) and then the literals.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
import numpy.typing as npt

from server.storage.errors import InvalidArgument

FORMAT = 1
#: One generation in this many is stored without a reference, bounding a read's chain.
KEYFRAME_INTERVAL = 100

_MAGIC = b"UP"
_KEYFRAME, _CODED = 0, 1
_HEADER = struct.Struct("<2sBBIII")
_F8 = np.dtype("<f8")
_U8 = np.dtype("<u8")
#: Positions whose genes name a child's candidate parents.
_PROBES = 4


def is_keyframe(generation: int) -> bool:
    """Whether ``generation`` is stored without a reference."""
    return generation % KEYFRAME_INTERVAL == 0


def encode(population: npt.NDArray[np.float64], reference: npt.NDArray[np.float64] | None) -> bytes:
    """The bytes of ``population`` (n, genes), coded against ``reference`` (m, genes) or,
    with None (or a reference of another width), on its own."""
    bits = np.ascontiguousarray(population, dtype=_F8).view(_U8)
    rows, genes = bits.shape
    if reference is None or reference.ndim != 2 or reference.shape[1] != genes:
        return _HEADER.pack(_MAGIC, FORMAT, _KEYFRAME, rows, genes, 0) + bits.tobytes()
    ref_bits = np.ascontiguousarray(reference, dtype=_F8).view(_U8)
    source = _sources(bits, ref_bits)
    packed = _runs(source)
    header = _HEADER.pack(_MAGIC, FORMAT, _CODED, rows, genes, len(packed))
    return header + packed + bits[source < 0].tobytes()


def decode(data: bytes, reference: npt.NDArray[np.float64] | None) -> npt.NDArray[np.float64]:
    """The (n, genes) float64 array that ``encode`` was given; ``reference`` must be the one
    it was coded against (ignored for a keyframe)."""
    magic, version, kind, rows, genes, packed_length = _HEADER.unpack_from(data)
    if magic != _MAGIC or version != FORMAT or kind not in (_KEYFRAME, _CODED):
        raise InvalidArgument(f"not a stored population (header {bytes(data[:4])!r})")
    body = memoryview(data)[_HEADER.size :]
    if kind == _KEYFRAME:
        return np.frombuffer(body, dtype=_F8).reshape(rows, genes).astype(np.float64)
    if reference is None or reference.shape[1] != genes:
        raise InvalidArgument("this population is coded against a reference; pass it")
    source = _unrun(bytes(body[:packed_length]), rows, genes)
    literal = source < 0
    ref_bits = np.ascontiguousarray(reference, dtype=_F8).view(_U8)
    bits = ref_bits[np.where(literal, 0, source), np.arange(genes)]
    bits[literal] = np.frombuffer(body[packed_length:], dtype=_U8)
    return bits.view(_F8)


def _sources(
    bits: npt.NDArray[np.uint64], ref_bits: npt.NDArray[np.uint64]
) -> npt.NDArray[np.intp]:
    """For each gene, a reference row holding the same bits at the same position, or -1.

    A child's candidate parents are the rows holding its genes at a few probe positions; at
    each gene the candidate whose run of matching genes reaches furthest ahead is taken, so
    a child bred by crossover reads as a few long runs. Genes no candidate explains
    (mutations, mostly) are looked up in their whole column."""
    genes = bits.shape[1]
    probes = np.unique(np.linspace(0, genes - 1, min(genes, _PROBES)).astype(np.intp))
    candidates = np.stack([_row_holding(ref_bits[:, p], bits[:, p]) for p in probes], axis=1)
    same = ref_bits[np.maximum(candidates, 0)] == bits[:, None, :]
    same &= (candidates >= 0)[:, :, None]
    position = np.arange(genes)
    # The first mismatch at or after each gene: the end of the run that starts there.
    ends = np.minimum.accumulate(np.where(same, genes, position)[..., ::-1], axis=-1)[..., ::-1]
    reach = ends - position
    best = reach.argmax(axis=1)
    source = np.take_along_axis(candidates, best, axis=1)
    source[np.take_along_axis(reach, best[:, None, :], axis=1)[:, 0, :] == 0] = -1
    child, gene = np.nonzero(source < 0)
    if child.size:
        column_match = ref_bits[:, gene] == bits[child, gene]
        found = column_match.any(axis=0)
        source[child[found], gene[found]] = column_match.argmax(axis=0)[found]
    return source


def _row_holding(
    column: npt.NDArray[np.uint64], values: npt.NDArray[np.uint64]
) -> npt.NDArray[np.intp]:
    """For each value, the lowest row of ``column`` holding it, or -1."""
    order = np.argsort(column, kind="stable")
    ordered = column[order]
    at = np.minimum(np.searchsorted(ordered, values), len(ordered) - 1)
    return np.where(ordered[at] == values, order[at], -1)


def _runs(source: npt.NDArray[np.intp]) -> bytes:
    """The source matrix as runs: per child its number of runs, then each run's first gene
    and source row (-1: literals), compressed."""
    change = np.ones(source.shape, dtype=bool)
    change[:, 1:] = source[:, 1:] != source[:, :-1]
    child, start = np.nonzero(change)
    counts = np.bincount(child, minlength=source.shape[0])
    payload = b"".join(
        (
            counts.astype("<u4").tobytes(),
            start.astype("<u4").tobytes(),
            source[change].astype("<i4").tobytes(),
        )
    )
    return zlib.compress(payload, 6)


def _unrun(packed: bytes, rows: int, genes: int) -> npt.NDArray[np.intp]:
    payload = np.frombuffer(zlib.decompress(packed), dtype="<u4")
    counts = payload[:rows].astype(np.intp)
    n_runs = int(counts.sum())
    start = payload[rows : rows + n_runs].astype(np.intp)
    value = payload[rows + n_runs :].view("<i4").astype(np.intp)
    flat_start = np.repeat(np.arange(rows) * genes, counts) + start
    lengths = np.diff(flat_start, append=rows * genes)
    return np.repeat(value, lengths).reshape(rows, genes)
