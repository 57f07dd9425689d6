"""Results of an experiment: generations, individuals, the best one, and replays of one.

A replay re-runs one stored chromosome with ``core.evaluation.evaluate.replay`` under its
generation's seed; the result must equal the stored fitness bit for bit, which the response
reports. Replays are bounded (robot-steps recorded and values returned) and the last few
traces are cached, since a chromosome never changes once stored.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from core.evaluation.evaluate import Trace, replay, world_for
from core.evaluation.organiser import genome_layout
from core.sim.env import TERMINATION_NAMES
from core.sim.world import N_FRONT_SENSORS
from core.spec import ExperimentSpec
from core.um.dominant import dominant_utilities
from core.um.genome import render_abstract_variables, render_utilities
from server.api.schemas import (
    ArenaOut,
    BestOut,
    CircleOut,
    CopyTrace,
    GenerationOut,
    GenerationPage,
    IndividualOut,
    IndividualPage,
    ObstacleOut,
    ReplayOut,
)
from server.api.services.experiments import load_spec
from server.errors import InvalidRequest, NotFoundError
from server.storage.base import Storage
from server.storage.records import ExperimentRecord, IndividualRecord

#: Largest copies * steps a replay may record (the trace holds ~30 floats per robot-step).
MAX_REPLAY_ROBOT_STEPS = 500_000
#: Largest number of numbers one replay response carries; a coarser stride keeps below it.
MAX_REPLAY_VALUES = 1_000_000
#: Largest number of genes one page of individuals carries.
MAX_PAGE_GENES = 500_000
_DECIMALS = 6
_SCAN_PAGE = 200


# -- generations and individuals ---------------------------------------------------------------


def generations(storage: Storage, experiment_id: str, limit: int, offset: int) -> GenerationPage:
    history = storage.generation_history(experiment_id)
    items = [GenerationOut.of(g) for g in history[offset : offset + limit]]
    return GenerationPage(items=items, total=len(history), limit=limit, offset=offset)


def individuals(
    storage: Storage,
    experiment_id: str,
    generation: int,
    limit: int,
    offset: int,
    chromosomes: bool,
) -> IndividualPage:
    record = storage.get_experiment(experiment_id)
    size = storage.get_generation(experiment_id, generation).size
    if chromosomes:
        n_genes = genome_layout(load_spec(record).organiser).n_genes
        largest = max(1, MAX_PAGE_GENES // n_genes)
        if limit > largest:
            raise InvalidRequest(
                f"limit={limit} individuals of {n_genes} genes exceeds the limit {largest} "
                f"per page ({MAX_PAGE_GENES} genes)",
                field="limit",
                value=limit,
                fix=f"lower limit to at most {largest} and page with offset, or pass "
                "chromosomes=false",
            )
    rows = storage.get_individuals(experiment_id, generation, limit=limit, offset=offset)
    return IndividualPage(
        items=[IndividualOut.of(r, chromosome=chromosomes) for r in rows],
        total=size,
        limit=limit,
        offset=offset,
    )


def best(storage: Storage, experiment_id: str) -> BestOut:
    record = storage.get_experiment(experiment_id)
    individual = _best_or_404(storage, record)
    layout = genome_layout(load_spec(record).organiser)
    return BestOut(
        **IndividualOut.of(individual).model_dump(),
        utilities=render_utilities(layout, individual.chromosome, precision=3),
        dominant_utilities=dominant_utilities(layout, individual.chromosome),
        abstract_variables=render_abstract_variables(layout, individual.chromosome, precision=3),
        layout=layout.to_dict(),
    )


def _best_or_404(storage: Storage, record: ExperimentRecord) -> IndividualRecord:
    individual = storage.best_individual(record.id)
    if individual is None:
        raise NotFoundError(
            f"experiment {record.id!r} ({record.status}) has no best individual yet: no "
            "generation has completed",
            field="experiment_id",
            value=record.id,
            fix=f"wait for its first generation; GET /experiments/{record.id} shows progress",
        )
    return individual


# -- the arena --------------------------------------------------------------------------------


def arena(storage: Storage, experiment_id: str) -> ArenaOut:
    """The experiment's resolved arena with the robot's body and sensor geometry."""
    spec = load_spec(storage.get_experiment(experiment_id))
    world = world_for(spec)
    resolved = world.arena.arena
    robot = world.robot
    return ArenaOut(
        name=resolved.name,
        description=resolved.description,
        width_m=resolved.width_m,
        height_m=resolved.height_m,
        obstacles=[
            ObstacleOut(
                polygon=None if o.polygon is None else list(o.polygon),
                circle=None
                if o.circle is None
                else CircleOut(center=o.circle.center, radius=o.circle.radius),
            )
            for o in resolved.obstacles
        ],
        robot_starts=list(resolved.robot_starts),
        moving_obstacle_starts=list(resolved.moving_obstacle_starts),
        body_radius_m=robot.body_radius_m,
        sensor_poses=[(float(x), float(y), float(h)) for x, y, h in world.sensor_poses],
        sensor_range_m=robot.sensor_range_m,
        sensor_aperture_rad=robot.sensor_aperture_rad,
        moving_obstacle_sensors=N_FRONT_SENSORS,
    )


# -- replays -----------------------------------------------------------------------------------


def locate(
    storage: Storage, experiment_id: str, generation: int | None, individual: int | None
) -> tuple[ExperimentRecord, IndividualRecord, int]:
    """The experiment, the individual to replay and its generation seed.

    No generation and no individual: the best so far; a generation alone: its fittest.
    """
    record = storage.get_experiment(experiment_id)
    if generation is None:
        if individual is not None:
            raise InvalidRequest(
                f"individual={individual} was given without a generation",
                field="generation",
                fix="pass generation too, or neither for the best individual so far",
            )
        chosen = _best_or_404(storage, record)
    else:
        size = storage.get_generation(experiment_id, generation).size
        if individual is None:
            chosen = _fittest(storage, experiment_id, generation)
        else:
            rows = storage.get_individuals(experiment_id, generation, limit=1, offset=individual)
            if not rows:
                raise NotFoundError(
                    f"individual={individual} does not exist in generation {generation} "
                    f"of {experiment_id!r}, which has {size} individuals",
                    field="individual",
                    value=individual,
                    fix=f"pick an index in 0..{size - 1}",
                )
            chosen = rows[0]
    seed = storage.get_generation(experiment_id, chosen.generation).seed
    return record, chosen, seed


def _fittest(storage: Storage, experiment_id: str, generation: int) -> IndividualRecord:
    fittest: IndividualRecord | None = None
    top = -math.inf
    offset = 0
    while rows := storage.get_individuals(
        experiment_id, generation, limit=_SCAN_PAGE, offset=offset
    ):
        for row in rows:
            if row.fitness is not None and row.fitness > top:
                fittest, top = row, row.fitness
        offset += len(rows)
    if fittest is None:
        raise NotFoundError(
            f"generation {generation} of {experiment_id!r} has no evaluated individual yet",
            field="generation",
            value=generation,
            fix="pass individual=<index> to replay an unevaluated one, or wait",
        )
    return fittest


def trace_of(spec: ExperimentSpec, individual: IndividualRecord, seed: int) -> Trace:
    robot_steps = spec.evaluation.copies * spec.evaluation.steps
    if robot_steps > MAX_REPLAY_ROBOT_STEPS:
        raise InvalidRequest(
            f"a replay of evaluation.copies*evaluation.steps={robot_steps} robot-steps exceeds "
            f"the server's replay limit {MAX_REPLAY_ROBOT_STEPS}",
            field="evaluation.steps",
            value=robot_steps,
            fix="replay it offline with core.evaluation.evaluate.replay from GET .../individuals",
        )
    return _cached_trace(spec, tuple(individual.chromosome.tolist()), int(seed))


@lru_cache(maxsize=4)
def _cached_trace(spec: ExperimentSpec, chromosome: tuple[float, ...], seed: int) -> Trace:
    return replay(spec, np.asarray(chromosome, dtype=np.float64), seed)


def _values_per_sample(trace: Trace) -> int:
    per_copy = (
        trace.poses.shape[2]
        + 1
        + trace.utilities.shape[2]
        + trace.abstract.shape[2]
        + 1
        + trace.sensors.shape[2]
    )
    return trace.poses.shape[0] * per_copy + trace.moving_obstacles.shape[1] * 3


def choose_stride(trace: Trace, stride: int | None) -> int:
    samples = trace.poses.shape[1]
    per_sample = _values_per_sample(trace)
    smallest = max(1, math.ceil(samples * per_sample / MAX_REPLAY_VALUES))
    if stride is None:
        return smallest
    if stride < smallest:
        raise InvalidRequest(
            f"stride={stride} would return about {samples // stride * per_sample} values, above "
            f"the limit {MAX_REPLAY_VALUES}",
            field="stride",
            value=stride,
            fix=f"use stride >= {smallest}, or leave it out to get the finest allowed",
        )
    return stride


def _rounded(array: np.ndarray) -> Any:
    """Nested lists of floats rounded to micro-units (metres, radians, charge)."""
    return np.round(array, _DECIMALS).tolist()


def replay_out(
    storage: Storage,
    experiment_id: str,
    generation: int | None,
    individual: int | None,
    stride: int | None,
) -> ReplayOut:
    record, chosen, seed = locate(storage, experiment_id, generation, individual)
    spec = load_spec(record)
    trace = trace_of(spec, chosen, seed)
    step = choose_stride(trace, stride)
    result = trace.result
    fitness = float(result.fitness[0])
    stored = chosen.fitness
    copies = [
        CopyTrace(
            copy_index=c,
            fitness=float(result.copy_fitness[0, c]),
            termination=TERMINATION_NAMES[int(result.termination[0, c])],
            termination_step=int(result.termination_step[0, c]),
            poses=_rounded(trace.poses[c, ::step]),
            active=trace.active[c, ::step].tolist(),
            utilities=_rounded(trace.utilities[c, ::step]),
            abstract=_rounded(trace.abstract[c, ::step]),
            battery=_rounded(trace.battery[c, ::step]),
            sensors=_rounded(trace.sensors[c, ::step]),
        )
        for c in range(trace.poses.shape[0])
    ]
    layout = genome_layout(spec.organiser)
    return ReplayOut(
        experiment_id=record.id,
        generation=chosen.generation,
        individual=chosen.index,
        generation_seed=seed,
        steps=spec.evaluation.steps,
        stride=step,
        dt_s=trace.dt_s,
        behaviours=list(result.behaviours),
        utility_behaviours=list(layout.utility_behaviours),
        fitness=fitness,
        stored_fitness=stored,
        reproduces_stored_fitness=None if stored is None else _same(fitness, stored),
        behaviour_share=result.behaviour_share[0].tolist(),
        copies=copies,
        moving_obstacles=_rounded(trace.moving_obstacles[::step]),
    )


def _same(replayed: float, stored: float) -> bool:
    return math.isclose(replayed, stored, rel_tol=1e-9, abs_tol=1e-12)


def arena_png(
    storage: Storage, experiment_id: str, generation: int | None, individual: int | None
) -> bytes:
    from core.render.replay import render_replay  # late: matplotlib is slow to import

    record, chosen, seed = locate(storage, experiment_id, generation, individual)
    spec = load_spec(record)
    trace = trace_of(spec, chosen, seed)
    title = (
        f"{record.name}: generation {chosen.generation}, individual {chosen.index}, "
        f"fitness {float(trace.result.fitness[0]):.3f} m"
    )
    return render_replay(world_for(spec), trace, title=title)
