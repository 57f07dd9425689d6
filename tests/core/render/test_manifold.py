"""The utility-manifold slices show the organiser's real arbitration: at every state of a
replayed evaluation, `arbitrate` picks the behaviour the rollout kernel picked."""

from __future__ import annotations

import numpy as np
import pytest

from core.evaluation.evaluate import replay
from core.evaluation.organiser import genome_layout
from core.render.manifold import arbitrate, render_manifold, slice_states
from core.sim.world import N_FRONT_SENSORS
from core.spec import ExperimentSpec
from core.um.utility import abstract_variable

QUARTET = ["B1.1", "B2.1", "B3.1", "B4.1"]


def _replayed(**encoding: str):
    spec = ExperimentSpec(
        organiser={"behaviours": QUARTET, **encoding}, evaluation={"steps": 300, "copies": 3}
    )
    layout = genome_layout(spec.organiser)
    genes = np.random.default_rng(11).uniform(-1.0, 1.0, layout.n_genes)
    return layout, genes, replay(spec, genes, generation_seed=5)


@pytest.fixture(scope="module")
def replayed():
    return _replayed()


@pytest.mark.parametrize(
    "encoding",
    [{}, {"variable_scaling": "normalised", "rate_encoding": "log"}],
    ids=["first-edition", "normalised-log"],
)
def test_arbitration_matches_the_kernels_choice_at_every_replayed_state(encoding) -> None:
    layout, genes, trace = _replayed(**encoding)
    checked, behaviours = 0, set()
    for copy in range(trace.active.shape[0]):
        executed = trace.active[copy] >= 0
        z = np.concatenate(
            [trace.sensors[copy], trace.battery[copy, :-1, None], trace.abstract[copy]], axis=1
        )[executed]
        utilities, winner = arbitrate(layout, genes, z)
        np.testing.assert_array_equal(winner, trace.active[copy][executed])
        np.testing.assert_allclose(utilities, trace.utilities[copy][executed], atol=1e-9)
        checked += int(executed.sum())
        behaviours |= set(winner.tolist())
    assert checked > 100 and len(behaviours) >= 2  # the check saw real switching


def test_a_slice_state_is_the_sum_spread_over_the_front_sensors(replayed) -> None:
    layout, genes, _ = replayed
    z = slice_states(layout, genes, np.array([0.0, 0.3]), np.array([0.2, 0.9]), "B2.1", 0.5)
    assert z.shape == (2, 2, layout.n_variables)
    np.testing.assert_allclose(z[1, 1, :N_FRONT_SENSORS], 0.3 / N_FRONT_SENSORS)
    assert np.all(z[..., N_FRONT_SENSORS : layout.battery_index] == 0.0)  # rear sensors
    np.testing.assert_allclose(z[:, 0, layout.battery_index], [0.2, 0.9])
    block = genes[layout.gene_slice("B2.1")][-3:]
    slot = layout.first_abstract_index + layout.utility_slot("B2.1")
    assert z[0, 0, slot] == pytest.approx(abstract_variable(*map(float, block), 0.5))
    others = [i for i in range(layout.first_abstract_index, layout.n_variables) if i != slot]
    assert np.all(z[..., others] == 0.0)


def test_manifold_figure_renders(replayed) -> None:
    layout, genes, _trace = replayed
    visited = {"B1.1": (np.array([0.01, 0.05]), np.array([0.8, 0.7]))}
    png = render_manifold(layout, genes, 0.3, visited=visited, title="random organiser")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
