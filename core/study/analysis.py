"""Numbers of the study report: bands over seeds, generations to a threshold, and what an
evolved organiser does (when it picks each behaviour, which polynomial terms drive it)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from core.evaluation.evaluate import Trace
from core.um.encoding import scale_states
from core.um.genome import GenomeLayout, split
from core.um.utility import utilities_reference

FRONT = slice(0, 6)
REAR = slice(6, 8)


@dataclass(frozen=True)
class Band:
    """Per generation, over seeds: mean, lowest and highest."""

    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray


def band(curves: Sequence[np.ndarray]) -> Band:
    """Curves of equal length (one per seed) -> their band; shorter runs are cut to the shortest."""
    n = min(len(c) for c in curves)
    stacked = np.stack([np.asarray(c[:n], dtype=np.float64) for c in curves])
    return Band(stacked.mean(axis=0), stacked.min(axis=0), stacked.max(axis=0))


def mean_sd(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for a single value)."""
    array = np.asarray(values, dtype=np.float64)
    sd = float(array.std(ddof=1)) if array.size > 1 else 0.0
    return float(array.mean()), sd


def generations_to(best_per_generation: np.ndarray, threshold: float) -> int | None:
    """The first generation whose best fitness reaches threshold; None if none does."""
    hits = np.flatnonzero(np.asarray(best_per_generation) >= threshold)
    return int(hits[0]) if hits.size else None


@dataclass(frozen=True)
class BehaviourUse:
    """How one behaviour was used over the executed steps of some traces."""

    code: str
    share: float  # of executed steps
    battery: float  # mean battery level while it was active
    front: float  # mean sum of the six front readings while active
    rear: float  # mean sum of the two rear readings while active
    activations: int  # times it was switched on
    battery_on_entry: float  # median battery level at the steps it was switched on


@dataclass(frozen=True)
class Switch:
    source: str
    target: str
    count: int
    battery: float  # median battery at the switch
    front: float  # median front-sensor sum at the switch


def _executed(trace: Trace, copy: int) -> int:
    active = trace.active[copy]
    ended = np.flatnonzero(active < 0)
    return int(ended[0]) if ended.size else active.shape[0]


def behaviour_use(traces: Sequence[Trace], behaviours: Sequence[str]) -> list[BehaviourUse]:
    """Per behaviour: share of steps, and the state it was chosen in, over every copy."""
    active, battery, front, rear, starts, entry_battery = [], [], [], [], [], []
    for trace in traces:
        for c in range(trace.active.shape[0]):
            n = _executed(trace, c)
            a = trace.active[c, :n]
            active.append(a)
            battery.append(trace.battery[c, :n])
            front.append(trace.sensors[c, :n, FRONT].sum(axis=1))
            rear.append(trace.sensors[c, :n, REAR].sum(axis=1))
            entries = np.r_[True, a[1:] != a[:-1]] if n else np.zeros(0, dtype=bool)
            starts.append(a[entries])
            entry_battery.append(trace.battery[c, :n][entries])
    a_all = np.concatenate(active)
    b_all, f_all, r_all = np.concatenate(battery), np.concatenate(front), np.concatenate(rear)
    s_all, e_all = np.concatenate(starts), np.concatenate(entry_battery)
    total = max(a_all.size, 1)
    out = []
    for k, code in enumerate(behaviours):
        mask = a_all == k
        used = bool(mask.any())
        out.append(
            BehaviourUse(
                code=code,
                share=float(mask.sum() / total),
                battery=float(b_all[mask].mean()) if used else float("nan"),
                front=float(f_all[mask].mean()) if used else float("nan"),
                rear=float(r_all[mask].mean()) if used else float("nan"),
                activations=int((s_all == k).sum()),
                battery_on_entry=float(np.median(e_all[s_all == k]))
                if (s_all == k).any()
                else float("nan"),
            )
        )
    return out


def switches(traces: Sequence[Trace], behaviours: Sequence[str]) -> list[Switch]:
    """Every kind of behaviour switch seen, most frequent first, with the state it happened in."""
    seen: dict[tuple[int, int], list[tuple[float, float]]] = {}
    for trace in traces:
        for c in range(trace.active.shape[0]):
            n = _executed(trace, c)
            a = trace.active[c, :n]
            for t in np.flatnonzero(a[1:] != a[:-1]) + 1:
                state = (float(trace.battery[c, t]), float(trace.sensors[c, t, FRONT].sum()))
                seen.setdefault((int(a[t - 1]), int(a[t])), []).append(state)
    rows = [
        Switch(
            behaviours[i],
            behaviours[j],
            len(states),
            float(np.median([s[0] for s in states])),
            float(np.median([s[1] for s in states])),
        )
        for (i, j), states in seen.items()
    ]
    return sorted(rows, key=lambda s: (-s.count, s.source, s.target))


@dataclass(frozen=True)
class Term:
    monomial: str
    coefficient: float
    contribution: float  # mean |coefficient * monomial| over the executed steps


def dominant_terms(
    layout: GenomeLayout, chromosome: np.ndarray, traces: Sequence[Trace], k: int = 5
) -> dict[str, list[Term]]:
    """Per utility: the k terms that contribute most, measured over the states really visited.

    A large coefficient on a monomial that is almost always 0 (a rear sensor, say) matters
    less than a modest one on the battery level; weighting by the visited states shows which
    terms drive the choices.
    """
    coefficients, _ = split(layout, chromosome)
    coefficients = coefficients.reshape(layout.n_utilities, layout.n_monomials)
    states = []
    for trace in traces:
        for c in range(trace.active.shape[0]):
            n = _executed(trace, c)
            z = np.concatenate(
                [trace.sensors[c, :n], trace.battery[c, :n, None], trace.abstract[c, :n]], axis=1
            )
            states.append(z)
    z_all = scale_states(layout, np.concatenate(states))  # what the polynomial saw
    monomials = np.prod(z_all[:, None, :] ** layout.monomial_exponents[None, :, :], axis=2)
    out: dict[str, list[Term]] = {}
    for u, code in enumerate(layout.utility_behaviours):
        weight = np.abs(monomials * coefficients[u][None, :]).mean(axis=0)
        order = np.argsort(-weight, kind="stable")[:k]
        out[code] = [
            Term(layout.monomial_names[m], float(coefficients[u, m]), float(weight[m]))
            for m in order
        ]
    return out


def utilities_match_trace(layout: GenomeLayout, chromosome: np.ndarray, trace: Trace) -> bool:
    """Sanity check of the analysis: utilities recomputed from the trace's states equal the
    utilities the kernel recorded (so the dominant terms describe what the robot computed)."""
    coefficients, _ = split(layout, chromosome)
    coefficients = coefficients.reshape(layout.n_utilities, layout.n_monomials)
    n = _executed(trace, 0)
    z = np.concatenate([trace.sensors[0, :n], trace.battery[0, :n, None], trace.abstract[0, :n]], 1)
    z = scale_states(layout, z)  # the trace holds raw states
    recomputed = utilities_reference(z, layout.monomial_exponents, coefficients)
    slots = [layout.behaviours.index(c) for c in layout.utility_behaviours]
    return bool(np.allclose(recomputed, trace.utilities[0, :n][:, slots], rtol=1e-9, atol=1e-9))
