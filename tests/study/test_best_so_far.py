"""The GA-vs-CMA-ES checkpoints score what each search had found by then: the best-so-far
individual, not the checkpoint generation's own best (CMA-ES keeps no elite)."""

from __future__ import annotations

import numpy as np

from server.study.runner import FetchPlan, best_so_far_generations


def test_best_so_far_points_at_the_first_generation_holding_the_running_maximum() -> None:
    best = np.array([1.0, 3.0, 2.0, 3.0, 5.0, 4.0])
    assert best_so_far_generations(best, [0, 2, 3, 5]) == {0: 0, 2: 1, 3: 1, 5: 4}


def test_checkpoints_include_the_last_generation() -> None:
    assert FetchPlan(sample_every=2, best_so_far=True).samples(5) == [0, 2, 4]
    assert FetchPlan(sample_every=2, best_so_far=True).samples(6) == [0, 2, 4, 5]
