"""The study's environment streams, which never mix.

An environment is the moving-obstacle noise of one evaluation, named by a 63-bit seed. Every
seed of the study is drawn the same way, from ``SeedSequence(entropy, spawn_key=(tag, index))``
(the top bit dropped), and the first spawn-key word is a purpose tag of its own per stream:

=========== ========= =================== ============================================
stream      tag       entropy             used for
=========== ========= =================== ============================================
training    ``GEN``   the run's spec seed  the GA's per-generation environments
tuning      ``TUN``   ``STUDY_SEED``       choosing our GA settings and the hand-coded
                                           baseline's thresholds
selection   ``SEL``   ``STUDY_SEED``       choosing which evolved organiser to report
validation  ``VAL``   ``STUDY_SEED``       the reported numbers (first and second edition)
broad       ``VBR``   ``STUDY_SEED``       the broader validation (third edition): fresh
                                           environments no earlier edition used, start
                                           poses drawn per episode
=========== ========= =================== ============================================

Two seeds of different streams come from different SeedSequence inputs (their spawn keys differ
in the first word, whatever the entropy), so they are independent draws; that no two drawn
seeds coincide over the ranges the study uses is checked numerically by the tests. Training
and validation are drawn exactly as the first edition drew them (`core.rng.generation_seed`,
`core.rng.validation_seed`), so its numbers regenerate.

The GA runs of the tuning study train on their own spec seeds, which lie in a block of their
own (`TUNING_RUN_SEEDS`), so they never train on an environment of a study run either.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from core.rng import STREAM_GENERATION, STREAM_VALIDATION, generation_seed, validation_seed

Stream = Literal["training", "tuning", "selection", "validation", "broad_validation"]

#: The purpose tag of each stream: the first spawn-key word of its SeedSequence.
STREAM_TAGS: dict[Stream, int] = {
    "training": STREAM_GENERATION,  # "GEN"
    "tuning": 0x54554E,  # "TUN"
    "selection": 0x53454C,  # "SEL"
    "validation": STREAM_VALIDATION,  # "VAL"
    "broad_validation": 0x564252,  # "VBR"
}

#: Entropy of the tuning, selection and validation streams (and the random baseline); it is
#: never a study run's seed.
STUDY_SEED = 2004
#: The streams as data.json describes them (second edition; the third's below).
STREAMS_NOTE = {
    "training": "each run's per-generation environments: SeedSequence(spec seed, (GEN, g))",
    "tuning": "SeedSequence(2004, (TUN, k)): the tuning study and the hand-coded re-tune",
    "selection": "SeedSequence(2004, (SEL, k)): which organiser each run reports",
    "validation": "SeedSequence(2004, (VAL, k)): every reported number",
}
#: The third edition reports every number on the broader validation instead.
THIRD_STREAMS_NOTE = STREAMS_NOTE | {
    "validation": "SeedSequence(2004, (VAL, k)): the earlier editions' reported numbers, "
    "not used by this one",
    "broad_validation": "SeedSequence(2004, (VBR, k)), start poses drawn per episode: every "
    "reported number (validation, baselines, deaths, oracle)",
}

#: Spec seeds of the study's runs lie below this; those of the tuning study's GA runs above.
MAX_RUN_SEED = 9_999
TUNING_RUN_SEED_BASE = 10_000


def environment_seed(stream: Stream, entropy: int, index: int) -> int:
    """Seed of environment `index` of a stream (for training: entropy = spec seed, index =
    generation)."""
    sequence = np.random.SeedSequence(entropy=entropy, spawn_key=(STREAM_TAGS[stream], index))
    return int(sequence.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def stream_seeds(stream: Stream, episodes: int, entropy: int = STUDY_SEED) -> list[int]:
    """The first `episodes` environments of a stream."""
    return [environment_seed(stream, entropy, k) for k in range(episodes)]


def tuning_seeds(episodes: int, offset: int = 0) -> list[int]:
    """Tuning environments offset .. offset + episodes - 1."""
    return [environment_seed("tuning", STUDY_SEED, offset + k) for k in range(episodes)]


def selection_seeds(episodes: int) -> list[int]:
    return stream_seeds("selection", episodes)


def validation_seeds(episodes: int) -> list[int]:
    """The first edition's validation environments (`core.rng.validation_seed`)."""
    return [validation_seed(STUDY_SEED, k) for k in range(episodes)]


def broad_validation_seeds(episodes: int) -> list[int]:
    """The broader validation's environments (third edition): a stream of their own, so no
    episode is one that the first and second editions validated on (`validation_seeds`), nor
    a tuning, selection or training one. Evaluate them under `evaluation.start_poses:
    drawn` (`core.study.validation.broad_validation_spec`) for start poses drawn per episode."""
    return stream_seeds("broad_validation", episodes)


def training_seeds(run_seed: int, generations: int) -> list[int]:
    """A run's per-generation environments, as the coordinator draws them."""
    return [generation_seed(run_seed, g) for g in range(generations)]


def tuning_run_seed(k: int) -> int:
    """Spec seed of the k-th GA run of the tuning study (k >= 0)."""
    return TUNING_RUN_SEED_BASE + k
