"""The checks of `validate_result` on a result's arrays (`ResultArrays`), vectorised: the
same rules as the per-individual checks of the list form, and the same messages, naming the
first individual that breaks one."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from core.sim.env import RUNNING
from server.execution.errors import InvalidResult
from server.execution.messages import BatchResult
from server.execution.result_arrays import TERMINATION_CODES

if TYPE_CHECKING:
    from server.execution.validate import Expectation

SUM_REL_TOL = 1e-9  # numpy's pairwise sum may differ from another summation order by ulps
SHARE_TOL = 1e-6


def _first(bad: np.ndarray) -> int | None:
    """The first row where ``bad`` (per row, or per row and column) holds, None if none."""
    rows = bad if bad.ndim == 1 else bad.any(axis=1)
    found = np.flatnonzero(rows)
    return int(found[0]) if found.size else None


def check_columns(expected: Expectation, result: BatchResult) -> None:
    """Raise InvalidResult naming the first individual of ``result`` that is not a valid
    evaluation under ``expected``."""
    assert result.arrays is not None
    arrays = result.arrays
    if arrays.copies != expected.copies:
        raise InvalidResult(
            f"the result's arrays hold {arrays.copies} copies per individual; the spec "
            f"evaluates {expected.copies} copies"
        )
    if arrays.behaviours != len(expected.behaviours):
        raise InvalidResult(
            f"the result's arrays hold {arrays.behaviours} behaviour shares per individual; "
            f"the organiser has {len(expected.behaviours)} behaviours "
            f"{list(expected.behaviours)}"
        )
    c = arrays.columns()
    negative = _first((c.fitness < 0) | (c.copy_fitness < 0).any(axis=1))
    if negative is not None:
        raise InvalidResult(
            f"results[{negative}] has negative fitness ({float(c.fitness[negative])!r}, copies "
            f"{c.copy_fitness[negative].tolist()!r}); fitness is distance travelled, never "
            "below 0"
        )
    if expected.fitness_measure == "min":
        combined = c.copy_fitness.min(axis=1)
        inconsistent = c.fitness != combined
    else:
        combined = c.copy_fitness.sum(axis=1)
        # math.isclose(fitness, combined, rel_tol=SUM_REL_TOL, abs_tol=1e-12), per row
        tolerance = np.maximum(SUM_REL_TOL * np.maximum(np.abs(c.fitness), combined), 1e-12)
        inconsistent = np.abs(c.fitness - combined) > tolerance
    bad = _first(inconsistent)
    if bad is not None:
        raise InvalidResult(
            f"results[{bad}].fitness={float(c.fitness[bad])!r} is not the "
            f"{expected.fitness_measure} {float(combined[bad])!r} of its copy_fitness"
        )
    unknown = c.termination >= len(TERMINATION_CODES)
    bad = _first(unknown)
    if bad is not None:
        copy = int(np.flatnonzero(unknown[bad])[0])
        raise InvalidResult(
            f"results[{bad}].termination[{copy}] has code {int(c.termination[bad, copy])}, "
            f"not one of the {len(TERMINATION_CODES)} codes of {list(TERMINATION_CODES)}"
        )
    running = c.termination == RUNNING
    steps = c.termination_step
    misfit = np.where(running, steps != -1, (steps < 1) | (steps > expected.steps))
    bad = _first(misfit)
    if bad is not None:
        copy = int(np.flatnonzero(misfit[bad])[0])
        name = TERMINATION_CODES[int(c.termination[bad, copy])]
        raise InvalidResult(
            f"results[{bad}].termination_step[{copy}]={int(steps[bad, copy])} does not fit "
            f"termination {name!r} (-1 when running, else 1..{expected.steps})"
        )
    share = c.behaviour_share
    off = (
        (share < -SHARE_TOL).any(axis=1)
        | (share > 1 + SHARE_TOL).any(axis=1)
        | (np.abs(share.sum(axis=1) - 1.0) > SHARE_TOL)
    )
    bad = _first(off)
    if bad is not None:
        raise InvalidResult(
            f"results[{bad}].behaviour_share={share[bad].tolist()!r} is not a distribution "
            "(each in [0, 1], sum 1)"
        )
