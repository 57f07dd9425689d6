"""`evaluate`: fitness of chromosomes under a spec and a generation seed; `replay`: the same
evaluation of one chromosome with a full per-step trace.

A chromosome's result is a pure function of (spec, generation_seed, chromosome): its robots'
random streams are keyed on the chromosome's bytes, and all individuals of a call share the
generation's moving-obstacle trajectory (common random numbers).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from core.behaviours.params import BehaviourParams
from core.evaluation.organiser import OrganiserTables, genome_layout
from core.evaluation.rollout import rollout
from core.evaluation.rollout2 import rollout_v2
from core.rng import STREAM_ENVIRONMENT, STREAM_ROBOT, chromosome_entropy, stream_keys
from core.sim.arena import Arena
from core.sim.env import TERMINATION_NAMES
from core.sim.obstacles import moving_obstacle_trajectory
from core.sim.starts import draw_start_poses
from core.sim.world import World
from core.spec import ExperimentSpec
from core.um.genome import split


@dataclass(frozen=True)
class EvaluationResult:
    """Per chromosome b and copy c."""

    fitness: np.ndarray  # (B,) combined by the spec's fitness measure
    copy_fitness: np.ndarray  # (B, N_e) metres travelled while a task behaviour was active
    termination: np.ndarray  # (B, N_e) int8 codes, see core.sim.env.TERMINATION_NAMES
    termination_step: np.ndarray  # (B, N_e) step of termination, -1 = survived
    behaviour_share: np.ndarray  # (B, n_available) share of executed steps per behaviour
    behaviours: tuple[str, ...]

    def termination_names(self) -> list[list[str]]:
        return [[TERMINATION_NAMES[int(c)] for c in row] for row in self.termination]


@dataclass(frozen=True)
class Trace:
    """Everything that happened in one chromosome's evaluation, per copy and step."""

    result: EvaluationResult
    poses: np.ndarray  # (N_e, T + 1, 3)
    active: np.ndarray  # (N_e, T) index into behaviours, -1 after termination
    utilities: np.ndarray  # (N_e, T, n_available)
    abstract: np.ndarray  # (N_e, T, n_util)
    battery: np.ndarray  # (N_e, T + 1)
    sensors: np.ndarray  # (N_e, T, n_sensors)
    moving_obstacles: np.ndarray  # (T + 1, n_moving, 3); copy 0's if they avoid robots
    dt_s: float
    # (N_e, T + 1, n_moving, 3) when the obstacles avoid robots: each copy meets its own
    copy_moving_obstacles: np.ndarray | None = None


#: Specs, and (spec, generation seed) trajectories, a process keeps: a coordinator verifies,
#: and a worker evaluates, generations of every experiment it serves in turn (a study of 50
#: on one coordinator), so the caches hold more than that; a trajectory is ~100 kB.
SPECS_KEPT = 256
TRAJECTORIES_KEPT = 64


@lru_cache(maxsize=SPECS_KEPT)
def world_for(spec: ExperimentSpec) -> World:
    """The compiled world of a spec (cached per process; specs are frozen). Specs that differ
    only in what the world does not depend on (seeds, the GA, the organiser) share one."""
    return _world(spec.resolved_arena(), spec.behaviour, spec.evaluation.dt_s)


@lru_cache(maxsize=16)
def _world(arena: Arena, behaviour: BehaviourParams, dt_s: float) -> World:
    return World.build(arena=arena, behaviour=behaviour, dt_s=dt_s)


@lru_cache(maxsize=8)
def start_poses(spec: ExperimentSpec, generation_seed: int) -> np.ndarray:
    """The copies' start poses (copies, 3) x_m, y_m, heading_rad in this environment: the
    arena's (`evaluation.start_poses: arena`) or drawn from its seed (`drawn`). Shared:
    never modify it (left writable, so that the kernels keep their compiled signature)."""
    ev = spec.evaluation
    if ev.start_poses == "arena":
        return world_for(spec).arena.robot_starts
    return draw_start_poses(spec.resolved_arena(), generation_seed, ev.copies)


@lru_cache(maxsize=TRAJECTORIES_KEPT)
def _trajectory(spec: ExperimentSpec, generation_seed: int) -> np.ndarray:
    _, n_moving, _ = trajectory_shape(spec)
    traj = moving_obstacle_trajectory(
        world_for(spec), generation_seed, spec.evaluation.steps, n_moving
    )
    traj.setflags(write=False)
    return traj


# Trajectories handed in by `provide_trajectory` (computed once elsewhere and carried), the
# last few, by (spec, generation seed): `trajectory` uses them instead of computing its own.
_PROVIDED: OrderedDict[tuple[ExperimentSpec, int], np.ndarray] = OrderedDict()
_PROVIDED_KEPT = TRAJECTORIES_KEPT
_provided_lock = threading.Lock()


def trajectory(spec: ExperimentSpec, generation_seed: int) -> np.ndarray:
    """The generation's moving-obstacle poses (steps + 1, n_moving, 3), read-only: as provided
    (`provide_trajectory`), else computed once per process (the last `TRAJECTORIES_KEPT`)."""
    key = (spec, int(generation_seed))
    provided = _PROVIDED.get(key)
    return provided if provided is not None else _trajectory(*key)


def moving_obstacle_starts(
    spec: ExperimentSpec, generation_seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """The moving obstacles' start poses (n_moving, 3) and random-stream keys (n_moving,),
    as `moving_obstacle_trajectory` draws them, for kernels that step the obstacles."""
    _, n_moving, _ = trajectory_shape(spec)
    starts = np.ascontiguousarray(world_for(spec).arena.moving_starts[:n_moving])
    return starts, stream_keys(int(generation_seed), STREAM_ENVIRONMENT, n_moving)


def trajectory_shape(spec: ExperimentSpec) -> tuple[int, int, int]:
    """The shape of a generation's moving-obstacle trajectory under ``spec``."""
    starts = len(world_for(spec).arena.moving_starts)
    n_moving = spec.evaluation.moving_obstacles
    return (spec.evaluation.steps + 1, starts if n_moving is None else min(n_moving, starts), 3)


def provide_trajectory(spec: ExperimentSpec, generation_seed: int, poses: np.ndarray) -> None:
    """Use ``poses`` as the generation's trajectory in this process from now on: what
    `trajectory` computes for it, computed once by another process and carried here (a
    result is the same only if it is bit for bit that). ValueError, and nothing kept, if
    its shape is not `trajectory_shape` or a value is not finite."""
    shape = trajectory_shape(spec)
    kept = np.array(poses, dtype=np.float64, copy=True)
    if kept.shape != shape:
        raise ValueError(f"a trajectory of shape {kept.shape}; this spec's is {shape}")
    if not np.isfinite(kept).all():
        raise ValueError("a trajectory holds a value that is not finite")
    kept.setflags(write=False)
    with _provided_lock:
        _PROVIDED[(spec, int(generation_seed))] = kept
        while len(_PROVIDED) > _PROVIDED_KEPT:
            _PROVIDED.popitem(last=False)


def prepare(spec: ExperimentSpec, generation_seed: int) -> None:
    """Compute now what every `evaluate` call of this generation shares (the world and the
    moving obstacles' trajectory, cached per process), e.g. while waiting for work."""
    trajectory(spec, int(generation_seed))


def evaluate(
    spec: ExperimentSpec, chromosomes: np.ndarray, generation_seed: int
) -> EvaluationResult:
    """Evaluate chromosomes (B, n_genes) with the generation's shared moving obstacles, on
    the spec's kernel (`evaluation.kernel`)."""
    return _run(spec, chromosomes, generation_seed, trace=False)[0]


def replay(spec: ExperimentSpec, chromosome: np.ndarray, generation_seed: int) -> Trace:
    """Re-run one chromosome recording everything; its result equals `evaluate`'s exactly."""
    result, arrays = _run(spec, np.asarray(chromosome)[None, :], generation_seed, trace=True)
    avoiding = spec.evaluation.obstacles_avoid == "robots"
    poses, active, utilities, abstract, battery, sensors, movers = arrays
    return Trace(
        result=result,
        poses=poses,
        active=active,
        utilities=utilities,
        abstract=abstract,
        battery=battery,
        sensors=sensors,
        moving_obstacles=movers[0] if avoiding else trajectory(spec, generation_seed),
        dt_s=spec.evaluation.dt_s,
        copy_moving_obstacles=movers if avoiding else None,
    )


def robot_keys(chromosomes: np.ndarray, generation_seed: int, copies: int) -> np.ndarray:
    """uint64 stream keys (B * copies,) keyed on each chromosome's bytes, never its index."""
    return np.concatenate(
        [
            stream_keys((generation_seed, *chromosome_entropy(c)), STREAM_ROBOT, copies)
            for c in chromosomes
        ]
    )


def _run(
    spec: ExperimentSpec, chromosomes: np.ndarray, generation_seed: int, trace: bool
) -> tuple[EvaluationResult, tuple[np.ndarray, ...]]:
    layout = genome_layout(spec.organiser)
    genes = np.ascontiguousarray(chromosomes, dtype=np.float64)
    if genes.ndim != 2 or genes.shape[1] != layout.n_genes:
        raise ValueError(
            f"chromosomes must have shape (B, {layout.n_genes}) for this spec; got {genes.shape}"
        )
    if not np.all(np.isfinite(genes)):
        raise ValueError("chromosomes must be finite (no NaN or infinity)")
    tables = OrganiserTables.from_layout(layout)
    world = world_for(spec)
    ev = spec.evaluation
    n_individuals = genes.shape[0]
    n_robots = n_individuals * ev.copies
    pairs = [split(layout, g) for g in genes]
    n_util = layout.n_utilities
    coefficients = np.ascontiguousarray(
        np.array([p[0] for p in pairs]).reshape(n_individuals, n_util, layout.n_monomials)
    )
    abstract = np.ascontiguousarray(
        np.array([p[1] for p in pairs]).reshape(n_individuals, n_util, 3)
    )
    moving_starts, moving_keys = moving_obstacle_starts(spec, int(generation_seed))
    avoiding = ev.obstacles_avoid == "robots"
    if avoiding:
        # Each robot's obstacles react to it: the kernel writes them here as it goes.
        trajectories = np.zeros((1, *trajectory_shape(spec)))
    else:
        # A writable copy (the cached one is read-only): kernel 2 is compiled for one array
        # type, which its avoiding branch writes.
        trajectories = np.array(trajectory(spec, int(generation_seed)))[None]
    n_available = len(layout.behaviours)

    fitness = np.zeros(n_robots)
    reason = np.zeros(n_robots, dtype=np.int8)
    termination_step = np.zeros(n_robots, dtype=np.int64)
    behaviour_steps = np.zeros((n_robots, n_available), dtype=np.int64)
    steps = ev.steps if trace else 1
    rows = n_robots if trace else 1
    n_sensors = world.robot.n_sensors
    arrays = (
        np.zeros((rows, steps + 1, 3)),
        np.full((rows, steps), -1, dtype=np.int64),
        np.zeros((rows, steps, n_available)),
        np.zeros((rows, steps, max(n_util, 1))),
        np.zeros((rows, steps + 1)),
        np.zeros((rows, steps, n_sensors)),
        np.zeros((rows if trace and avoiding else 1, *trajectories.shape[1:])),
    )
    kernel_args = (
        coefficients,
        abstract,
        layout.monomial_vars,
        layout.state_scale,
        layout.state_offset,
        layout.variable_scaling != "none",
        tables.behaviour_ids,
        tables.utility_slots,
        tables.is_task,
        ev.copies,
        start_poses(spec, int(generation_seed)),
        robot_keys(genes, generation_seed, ev.copies),
        trajectories,
        np.zeros(n_individuals, dtype=np.int64),
        ev.steps,
        ev.dt_s / ev.battery_life_s,
        ev.charging != "while_moving",
        ev.task_credit != "path",
    )
    outputs = (
        world.drive,
        world.behaviour,
        world.geometry,
        fitness,
        reason,
        termination_step,
        behaviour_steps,
        trace,
        *arrays[:6],
    )
    # Kernel 1 stays selectable and exact: experiments stored before kernel 2 name it. Only
    # kernel 2 has the third edition's model (kernel 1's specs refuse it: core.spec).
    if ev.kernel == 1:
        rollout(*kernel_args, *outputs)
    else:
        third = (ev.charging == "at_rest_no_drain", ev.task_credit == "own_motion_carried")
        rollout_v2(*kernel_args, *third, *outputs, avoiding, moving_starts, moving_keys, arrays[6])
    copy_fitness = fitness.reshape(n_individuals, ev.copies)
    combined = copy_fitness.sum(axis=1) if ev.fitness_measure == "sum" else copy_fitness.min(axis=1)
    executed = behaviour_steps.reshape(n_individuals, ev.copies, n_available).sum(axis=1)
    share = executed / np.maximum(executed.sum(axis=1, keepdims=True), 1)
    result = EvaluationResult(
        fitness=combined,
        copy_fitness=copy_fitness,
        termination=reason.reshape(n_individuals, ev.copies),
        termination_step=termination_step.reshape(n_individuals, ev.copies),
        behaviour_share=share,
        behaviours=layout.behaviours,
    )
    return result, arrays
