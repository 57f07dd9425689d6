"""Slices of the utility manifold: each utility, and which behaviour wins, against the sum of
the front sensors and the battery level E (the picture the method is named for).

A slice fixes every other state variable: the front-sensor sum s is spread evenly over the six
front sensors, the rear sensors read 0, and the abstract variable of the behaviour that was
active is its eq. 9 value t_active_s seconds after it was switched on (the others are 0). The
winner is chosen as the rollout kernel chooses (`arbitrate`): the highest utility, the
zero-utility behaviour at 0, ties to the earlier-listed behaviour.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from core.render.arena import new_figure, png_bytes
from core.render.colours import behaviour_colour, behaviour_label
from core.sim.world import N_FRONT_SENSORS
from core.um.encoding import scale_states
from core.um.genome import GenomeLayout, split
from core.um.utility import abstract_variable, utilities_reference

GRID = (121, 101)  # front-sensor sums x battery levels
PANEL_IN = 2.6


def arbitrate(
    layout: GenomeLayout, chromosome: np.ndarray, z: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Utilities of every available behaviour (n, n_available) at raw states z (n, n_variables;
    sensors and E as the trace records them), and the index of the behaviour the organiser
    picks at each (n,). The layout's decoding applies: `split` decodes the rates, and the
    sensed variables are scaled as the kernel scales them (`scale_states`)."""
    coefficients, _ = split(layout, chromosome)
    coefficients = coefficients.reshape(layout.n_utilities, layout.n_monomials)
    own = utilities_reference(scale_states(layout, z), layout.monomial_exponents, coefficients)
    columns = [
        own[:, layout.utility_slot(c)] if c != layout.zero_utility else np.zeros(own.shape[0])
        for c in layout.behaviours
    ]
    utilities = np.stack(columns, axis=1)
    return utilities, np.argmax(utilities, axis=1)  # argmax: the first of equal maxima


def slice_states(
    layout: GenomeLayout,
    chromosome: np.ndarray,
    front_sums: np.ndarray,
    energies: np.ndarray,
    active: str,
    t_active_s: float = 0.0,
) -> np.ndarray:
    """Raw states (len(energies), len(front_sums), n_variables) of the slice while `active`
    runs (its abstract variable from the decoded b1, b2, |b3|)."""
    _, b = split(layout, chromosome)
    b = b.reshape(layout.n_utilities, 3)
    s_grid, e_grid = np.meshgrid(front_sums, energies)
    z = np.zeros((*s_grid.shape, layout.n_variables))
    z[..., :N_FRONT_SENSORS] = s_grid[..., None] / N_FRONT_SENSORS
    z[..., layout.battery_index] = e_grid
    slot = layout.utility_slot(active)
    if slot >= 0:
        z[..., layout.first_abstract_index + slot] = abstract_variable(
            float(b[slot, 0]), float(b[slot, 1]), float(b[slot, 2]), t_active_s
        )
    return z


def render_manifold(
    layout: GenomeLayout,
    chromosome: np.ndarray,
    front_max: float,
    visited: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
    t_active_s: float = 0.0,
    title: str = "",
) -> bytes:
    """PNG: top row, each utility over (front-sensor sum, E) while the zero-utility behaviour
    (or the first) runs, with its zero contour; bottom row, per behaviour that was running, the
    behaviour the organiser switches to there. visited[code] = (front sums, E) of the states
    the robot met while `code` ran, drawn as dots over its panel."""
    fronts = np.linspace(0.0, front_max, GRID[0])
    energies = np.linspace(0.0, 1.0, GRID[1])
    codes = layout.behaviours
    columns = max(len(codes), layout.n_utilities)
    fig = new_figure((PANEL_IN * columns + 0.6, 2 * PANEL_IN + 0.9))
    axes = fig.subplots(2, columns, squeeze=False, sharex=True, sharey=True)
    extent = (0.0, front_max, 0.0, 1.0)
    resting = layout.zero_utility or codes[0]
    z = slice_states(layout, chromosome, fronts, energies, resting, t_active_s)
    utilities, _ = arbitrate(layout, chromosome, z.reshape(-1, layout.n_variables))
    for k, code in enumerate(layout.utility_behaviours):
        ax = axes[0][k]
        assert isinstance(ax, Axes)
        values = utilities[:, codes.index(code)].reshape(len(energies), len(fronts))
        limit = float(np.abs(values).max()) or 1.0
        image = ax.imshow(
            values,
            origin="lower",
            extent=extent,
            aspect="auto",
            cmap="RdBu_r",
            vmin=-limit,
            vmax=limit,
        )
        if values.min() < 0 < values.max():
            ax.contour(fronts, energies, values, levels=[0.0], colors="black", linewidths=0.8)
        fig.colorbar(image, ax=ax, fraction=0.05, pad=0.02)
        ax.set_title(f"U[{code}] while {resting} runs", fontsize=8)
    for k in range(layout.n_utilities, columns):
        axes[0][k].set_visible(False)
    colours = ListedColormap([behaviour_colour(c) for c in codes])
    for k, code in enumerate(codes):
        ax = axes[1][k]
        assert isinstance(ax, Axes)
        z = slice_states(layout, chromosome, fronts, energies, code, t_active_s)
        _, winner = arbitrate(layout, chromosome, z.reshape(-1, layout.n_variables))
        ax.imshow(
            winner.reshape(len(energies), len(fronts)),
            origin="lower",
            extent=extent,
            aspect="auto",
            cmap=colours,
            vmin=-0.5,
            vmax=len(codes) - 0.5,
            interpolation="nearest",
        )
        if visited and code in visited:
            s, e = visited[code]
            ax.scatter(s, e, s=1.5, c="black", alpha=0.25, lw=0, rasterized=True)
        ax.set_title(f"winner while {code} runs", fontsize=8)
    for k in range(len(codes), columns):
        axes[1][k].set_visible(False)
    for row in axes:
        row[0].set_ylabel("battery E")
    for ax in axes[1]:
        ax.set_xlabel("front sensors (sum)")
        ax.set_xlim(0.0, front_max)
    fig.legend(
        handles=[Patch(color=behaviour_colour(c), label=behaviour_label(c)) for c in codes],
        loc="outside lower center",
        ncols=min(len(codes), 4),
        fontsize=8,
    )
    when = f"{t_active_s:g} s after it was switched on" if t_active_s else "as it is switched on"
    fig.suptitle(
        (title + "\n" if title else "")
        + f"utility manifold slices: rear sensors 0, the running behaviour's x {when}"
        + ("; dots: states met while it ran" if visited else ""),
        fontsize=9,
    )
    return png_bytes(fig)
