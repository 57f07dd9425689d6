"""A generation's chromosomes as one compact, exactly reversible byte string.

Offspring of a GA share most genes with the population they were bred from: single-point
crossover copies two runs of a parent's genes, mutation changes a few. So a generation is
stored against the generation before it (its *reference*): for every gene, the row of the
reference whose gene at the same position has the same bits, or a marker saying the gene is
a *literal* whose 8 bytes follow. Each child's sources are a few long runs, which zlib
compresses to a few bytes per child; literals are stored raw (random mantissas do not
compress). A generation with no reference (a keyframe: the first one, and one in every
``KEYFRAME_INTERVAL`` so that reading any generation decodes a bounded chain) is all
literals. Decoding gives back every chromosome bit for bit, whatever produced it: nothing
here assumes how the GA breeds, only that equal bits are common.

Layout (little-endian): ``b"UP"``, format (u8), width (u8: bytes per source row number, 1
or 2; 0 for a population stored on its own), rows (u32), genes (u32), compressed length
(u32); then a population on its own holds its genes as float64, a coded one the
zlib-compressed source matrix (rows x genes, row-major, the marker 255 or 65535 for a
literal) and then the literals in row-major order.
"""

from __future__ import annotations

import struct
import zlib

import numba
import numpy as np
import numpy.typing as npt

from server.storage.errors import InvalidArgument

FORMAT = 1
#: One generation in this many is stored without a reference, bounding a read's chain.
KEYFRAME_INTERVAL = 100

_MAGIC = b"UP"
_HEADER = struct.Struct("<2sBBIII")
_F8 = np.dtype("<f8")
_U8 = np.dtype("<u8")
# Bytes per source row number: its dtype, and the value that marks a literal.
_SOURCES: dict[int, np.dtype[np.unsignedinteger]] = {1: np.dtype("u1"), 2: np.dtype("<u2")}
_MARKERS = {1: 255, 2: 65535}


def is_keyframe(generation: int) -> bool:
    """Whether ``generation`` is stored without a reference."""
    return generation % KEYFRAME_INTERVAL == 0


def encode(population: npt.NDArray[np.float64], reference: npt.NDArray[np.float64] | None) -> bytes:
    """The bytes of ``population`` (n, genes), coded against ``reference`` (m, genes) or,
    with None (or a reference of another width or of 65,535 rows or more), on its own."""
    bits = np.ascontiguousarray(population, dtype=_F8).view(_U8)
    rows, genes = bits.shape
    width = _source_width(reference, genes)
    if width == 0:
        return _HEADER.pack(_MAGIC, FORMAT, 0, rows, genes, 0) + bits.tobytes()
    assert reference is not None
    source = _sources(bits, np.ascontiguousarray(reference, dtype=_F8).view(_U8))
    literal = source < 0
    marker = _MARKERS[width]
    packed = zlib.compress(np.where(literal, marker, source).astype(_SOURCES[width]).tobytes(), 6)
    header = _HEADER.pack(_MAGIC, FORMAT, width, rows, genes, len(packed))
    return header + packed + bits[literal].tobytes()


def decode(data: bytes, reference: npt.NDArray[np.float64] | None) -> npt.NDArray[np.float64]:
    """The (n, genes) float64 array that ``encode`` was given; ``reference`` must be the one
    it was coded against (ignored for a keyframe)."""
    magic, version, width, rows, genes, packed_length = _HEADER.unpack_from(data)
    if magic != _MAGIC or version != FORMAT or width not in (0, *_SOURCES):
        raise InvalidArgument(f"not a stored population (header {bytes(data[:4])!r})")
    body = memoryview(data)[_HEADER.size :]
    if width == 0:
        return np.frombuffer(body, dtype=_F8).reshape(rows, genes).astype(np.float64)
    if reference is None or reference.shape[1] != genes:
        raise InvalidArgument("this population is coded against a reference; pass it")
    packed = zlib.decompress(body[:packed_length])
    source = np.frombuffer(packed, dtype=_SOURCES[width]).reshape(rows, genes)
    literal = source == _MARKERS[width]
    ref_bits = np.ascontiguousarray(reference, dtype=_F8).view(_U8)
    bits = ref_bits[np.where(literal, 0, source), np.arange(genes)]
    bits[literal] = np.frombuffer(body[packed_length:], dtype=_U8)
    return bits.view(_F8)


def _source_width(reference: npt.NDArray[np.float64] | None, genes: int) -> int:
    """Bytes per source row number (0: store the population on its own)."""
    if reference is None or reference.ndim != 2 or reference.shape[1] != genes:
        return 0
    return next((w for w, marker in _MARKERS.items() if reference.shape[0] < marker), 0)


def _sources(
    bits: npt.NDArray[np.uint64], ref_bits: npt.NDArray[np.uint64]
) -> npt.NDArray[np.intp]:
    """For each gene, a reference row holding the same bits at the same position, or -1."""
    source = np.empty(bits.shape, dtype=np.intp)
    _find_sources(bits, ref_bits, source)
    return source


@numba.njit(cache=True, nogil=True)
def _find_sources(
    bits: npt.NDArray[np.uint64], ref_bits: npt.NDArray[np.uint64], source: npt.NDArray[np.intp]
) -> None:  # pragma: no cover - compiled
    # A child's run of genes from one parent goes on while that parent's next gene matches;
    # only where it stops (a crossover point, a mutation) are the reference's rows scanned,
    # lowest first, so a generation costs about one comparison per gene.
    rows, genes = bits.shape
    for i in range(rows):
        current = -1
        for j in range(genes):
            value = bits[i, j]
            if current >= 0 and ref_bits[current, j] == value:
                source[i, j] = current
                continue
            found = -1
            for r in range(ref_bits.shape[0]):
                if ref_bits[r, j] == value:
                    found = r
                    break
            source[i, j] = found
            if found >= 0:
                current = found
