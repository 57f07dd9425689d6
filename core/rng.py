"""Seeding: every random stream of a run is derived from the spec's seed with SeedSequence.

Compiled kernels cannot carry a numpy Generator, so their per-robot streams are counter-based:
`uniform(key, counter)` hashes a 64-bit key (drawn from a SeedSequence) and a draw counter
with SplitMix64. A robot's draws therefore depend only on its own key and how many it has
taken, never on which robots share its batch.
"""

from __future__ import annotations

import hashlib

import numpy as np
from numba import njit, uint64

# spawn_key tags that keep the streams of one run apart.
STREAM_ENVIRONMENT = 0x454E56  # moving obstacles of a generation ("ENV")
STREAM_ROBOT = 0x524F42  # behaviour randomness of an evaluated robot ("ROB")
STREAM_GENERATION = 0x47454E  # per-generation evaluation seeds ("GEN")
STREAM_VALIDATION = 0x56414C  # fresh environments for validating evolved organisers ("VAL")
STREAM_BASELINE = 0x524E44  # random organisers of a study's baseline ("RND")
STREAM_STARTS = 0x535441  # robot start poses drawn per episode ("STA", evaluation.start_poses)
STREAM_CMA = 0x434D41  # CMA-ES: its initial mean and each generation's samples ("CMA")

_GOLDEN = uint64(0x9E3779B97F4A7C15)
_MIX1 = uint64(0xBF58476D1CE4E5B9)
_MIX2 = uint64(0x94D049BB133111EB)


@njit(cache=True, inline="always", error_model="numpy")
def uniform(key: np.uint64, counter: int) -> float:
    """The counter-th draw, uniform on [0, 1), of the stream with this key."""
    z = key + _GOLDEN * uint64(counter + 1)
    z = (z ^ (z >> uint64(30))) * _MIX1
    z = (z ^ (z >> uint64(27))) * _MIX2
    z = z ^ (z >> uint64(31))
    return float(z >> uint64(11)) * (1.0 / 9007199254740992.0)


def stream_keys(entropy: int | tuple[int, ...], tag: int, n: int) -> np.ndarray:
    """n independent uint64 stream keys from SeedSequence(entropy, spawn_key=(tag,))."""
    sequence = np.random.SeedSequence(entropy=entropy, spawn_key=(tag,))
    return sequence.generate_state(max(n, 1), dtype=np.uint64)[:n].copy()


def chromosome_entropy(chromosome: np.ndarray) -> tuple[int, ...]:
    """Four 32-bit words from a BLAKE2b digest of the chromosome's float64 bytes.

    Keying a robot's randomness on its chromosome (not its index in a batch) makes fitness a
    pure function of (spec, generation seed, chromosome).
    """
    digest = hashlib.blake2b(
        np.ascontiguousarray(chromosome, dtype="<f8").tobytes(), digest_size=16
    )
    raw = digest.digest()
    return tuple(int.from_bytes(raw[k : k + 4], "little") for k in range(0, 16, 4))


def generation_seed(experiment_seed: int, generation: int) -> int:
    """The evaluation seed of one generation: moving-obstacle noise shared by its individuals."""
    sequence = np.random.SeedSequence(
        entropy=experiment_seed, spawn_key=(STREAM_GENERATION, generation)
    )
    return int(sequence.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def validation_seed(study_seed: int, episode: int) -> int:
    """The seed of validation episode k: moving-obstacle noise no evolution ever saw.

    Generation seeds come from the GEN stream of an experiment's seed; these come from the VAL
    stream, so no generation of any run shares an environment with a validation episode.
    """
    sequence = np.random.SeedSequence(entropy=study_seed, spawn_key=(STREAM_VALIDATION, episode))
    return int(sequence.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
