"""Response models of the REST API, built from storage records (never ORM rows)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from server.storage.records import (
    ExperimentStatus,
    GenerationRecord,
    GenerationStatus,
    IndividualRecord,
)


class BestSoFarOut(BaseModel):
    fitness: float
    generation: int
    index: int


class Timings(BaseModel):
    created_at: datetime
    updated_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    elapsed_s: float | None = Field(
        description="the time it has spent running: its generations' wall time (a running "
        "one's open generation so far); the time it was paused or queued is not counted"
    )


class RollbackOut(BaseModel):
    """The run was sent back to ``from_generation`` at ``reached_generation``: the
    generations between used results of ``identity`` unverified, and were computed again."""

    epoch: int = Field(description="1 for the first rollback, 2 for the next, ...")
    from_generation: int
    reached_generation: int
    identity: str = Field(description="the worker identity caught")
    reason: str
    at: datetime
    reopened: bool = Field(
        default=False,
        description="the experiment had completed before the identity was caught: it was "
        "reopened, and completes again once the generations from from_generation are computed "
        "again",
    )


class ExperimentSummary(BaseModel):
    id: str
    name: str
    status: ExperimentStatus
    created_at: datetime
    current_generation: int = Field(description="completed generations = the next to run")
    generations: int = Field(description="spec.ga.generations")
    progress: float = Field(
        ge=0,
        le=1,
        description="current_generation / generations; "
        "1 once completed (a fitness threshold may stop a run early)",
    )
    best_fitness: float | None
    tags: list[str] = Field(default_factory=list, description="sorted")
    archived: bool = Field(default=False, description="hidden from the default list")
    group_id: str | None = Field(default=None, description="the sweep it was submitted in")


class WorkerRejectionsOut(BaseModel):
    worker: str | None = Field(
        description="the worker name the refused results claimed (null: none could be read, "
        "or names past the storage cap, counted together)"
    )
    total: int
    by_reason: dict[str, int] = Field(description="verification, quarantined, invalid")


class ExperimentDetail(ExperimentSummary):
    seed: int
    owner: str | None
    spec: dict[str, Any]
    best: BestSoFarOut | None
    timings: Timings
    rejected_results: int = Field(
        description="worker results the coordinator refused, each counted (twenty forgeries "
        "for one batch are twenty)"
    )
    rejected_by_reason: dict[str, int] = Field(
        description="rejected_results by reason: verification (disproved by re-evaluation), "
        "quarantined (from a quarantined worker), invalid (malformed)"
    )
    rejected_unstored: int = Field(
        default=0,
        description="of rejected_results, those counted past the storage caps (1000 per "
        "experiment, 100 per worker name) without a row of their own",
    )
    rejected_workers: int = Field(
        description="distinct worker names with a refused result stored as a row (names past "
        "the storage cap are counted together, as a null worker in rejected_by_worker)"
    )
    rejected_by_worker: list[WorkerRejectionsOut] = Field(
        description="the 20 worker names with the most refused results, most first"
    )
    error: str | None
    rollbacks: list[RollbackOut] = Field(
        default_factory=list,
        description="each time the run was sent back to an earlier generation because a "
        "worker identity whose results it used unverified was caught, first first",
    )
    note: str | None = Field(default=None, description="what a person wrote on it")
    archived_at: datetime | None = None


class ExperimentPageOut(BaseModel):
    items: list[ExperimentSummary]
    total: int
    limit: int
    offset: int


class QuantilesOut(BaseModel):
    """A complete generation's fitness distribution: ``p0`` is its min, ``p100`` its best."""

    p0: float
    p10: float
    p25: float
    p50: float = Field(description="the median")
    p75: float
    p90: float
    p100: float

    @classmethod
    def of(cls, record: GenerationRecord) -> QuantilesOut | None:
        if record.quantiles is None or record.min is None or record.best is None:
            return None
        p10, p25, p50, p75, p90 = record.quantiles
        return cls(p0=record.min, p10=p10, p25=p25, p50=p50, p75=p75, p90=p90, p100=record.best)


class GenerationOut(BaseModel):
    generation: int
    seed: int = Field(description="the generation seed used by every evaluation in it")
    status: GenerationStatus
    size: int
    evaluations: int
    best: float | None
    mean: float | None
    min: float | None
    std: float | None
    started_at: datetime
    finished_at: datetime | None
    wall_s: float | None
    quantiles: QuantilesOut | None = Field(
        description="the fitness percentiles of the population (numpy.quantile, linear), "
        "null until the generation is complete"
    )

    @classmethod
    def of(cls, record: GenerationRecord) -> GenerationOut:
        return cls(
            generation=record.generation,
            seed=record.seed,
            status=record.status,
            size=record.size,
            evaluations=record.evaluations,
            best=record.best,
            mean=record.mean,
            min=record.min,
            std=record.std,
            started_at=record.started_at,
            finished_at=record.finished_at,
            wall_s=record.wall_s,
            quantiles=QuantilesOut.of(record),
        )


class GenerationPage(BaseModel):
    items: list[GenerationOut]
    total: int
    limit: int
    offset: int


class IndividualOut(BaseModel):
    generation: int
    index: int
    fitness: float | None
    copy_fitness: list[float] | None
    termination: Any
    behaviour_share: Any
    chromosome: list[float] | None = Field(description="null when chromosomes=false")
    evaluated_at: datetime | None
    worker: str | None

    @classmethod
    def of(cls, record: IndividualRecord, *, chromosome: bool = True) -> IndividualOut:
        return cls(
            generation=record.generation,
            index=record.index,
            fitness=record.fitness,
            copy_fitness=None if record.copy_fitness is None else record.copy_fitness.tolist(),
            termination=record.termination,
            behaviour_share=record.behaviour_share,
            chromosome=record.chromosome.tolist() if chromosome else None,
            evaluated_at=record.evaluated_at,
            worker=record.worker,
        )


class IndividualPage(BaseModel):
    items: list[IndividualOut]
    total: int
    limit: int
    offset: int


class BestOut(IndividualOut):
    utilities: dict[str, str] = Field(description="utility polynomial per behaviour")
    dominant_utilities: dict[str, str] = Field(
        description="per utility behaviour, its polynomial with only its largest terms (as "
        "`umevo results` prints them)"
    )
    abstract_variables: dict[str, str] = Field(description="x(t) per utility behaviour")
    layout: dict[str, Any] = Field(description="the genome layout: variables, monomials, genes")


class CopyTrace(BaseModel):
    copy_index: int
    fitness: float
    termination: str = Field(description="running (survived), collision, collision_moving, battery")
    termination_step: int = Field(description="step it ended at; -1 = survived")
    poses: list[list[float]] = Field(description="(samples + 1) x [x_m, y_m, heading_rad]")
    active: list[int] = Field(description="index into behaviours per sample; -1 = terminated")
    utilities: list[list[float]] = Field(description="per sample, one value per behaviour")
    abstract: list[list[float]] = Field(description="per sample, one x per utility behaviour")
    battery: list[float] = Field(description="charge in [0, 1] per pose sample")
    sensors: list[list[float]] = Field(description="per sample, one reading per IR sensor")


class ReplayOut(BaseModel):
    experiment_id: str
    generation: int
    individual: int
    generation_seed: int
    steps: int
    stride: int = Field(description="sample k is step k * stride")
    dt_s: float
    behaviours: list[str]
    utility_behaviours: list[str]
    fitness: float
    stored_fitness: float | None
    reproduces_stored_fitness: bool | None = Field(
        description="the replayed fitness equals the stored one; null before it is evaluated"
    )
    behaviour_share: list[float]
    copies: list[CopyTrace]
    moving_obstacles: list[list[list[float]]] = Field(
        description="per pose sample, [x_m, y_m, heading_rad] of each moving obstacle"
    )


class Check(BaseModel):
    ok: bool
    error: str | None = Field(
        default=None,
        description="what is wrong, e.g. 'unreachable (OperationalError)' or 'the database "
        "schema is not migrated (no revision, head 0001): run umevo db upgrade'",
    )


class HealthOut(BaseModel):
    status: Literal["ok", "unavailable"]
    database: Check = Field(description="reachable and migrated to the newest revision")
    redis: Check | None = Field(description="null when UMEVO_REDIS_URL is unset")


class QuarantineOut(BaseModel):
    """A worker whose result did not survive the coordinator's re-evaluation: its results
    for the experiment are refused."""

    worker: str = Field(description="the name its results carry, hostname:pid")
    experiment_id: str
    generation: int = Field(description="where the disproved result was")
    batch: int
    reason: str = Field(description="what re-evaluating the chromosome gave instead")
    since: datetime


class WorkerOut(BaseModel):
    name: str
    hostname: str | None
    state: str
    queues: list[str]
    successful_job_count: int
    failed_job_count: int
    last_heartbeat: datetime | None
    quarantined: bool = Field(
        default=False, description="its results are refused for some experiment"
    )
    quarantine_reason: str | None = Field(
        default=None, description="the latest disproved result of this worker, if quarantined"
    )


class WorkersOut(BaseModel):
    kind: Literal["local", "rq"]
    processes: int | None = Field(description="local evaluation processes (kind=local)")
    queue: str | None = Field(
        default=None,
        description="the RQ queue this server dispatches to (kind=rq): a worker evaluates its "
        "experiments when its queues include it",
    )
    workers: list[WorkerOut]
    quarantined: list[QuarantineOut] = Field(
        default_factory=list,
        description="every quarantined worker and experiment, newest first, alive or not",
    )


class CircleOut(BaseModel):
    center: tuple[float, float]
    radius: float


class ObstacleOut(BaseModel):
    polygon: list[tuple[float, float]] | None = Field(description="closed polygon, metres")
    circle: CircleOut | None


class ArenaOut(BaseModel):
    """The resolved arena of an experiment and what a drawing of its robots needs."""

    name: str
    description: str
    width_m: float
    height_m: float
    obstacles: list[ObstacleOut] = Field(description="stationary; the walls are the bounds")
    robot_starts: list[tuple[float, float, float]] = Field(description="(x_m, y_m, heading_deg)")
    moving_obstacle_starts: list[tuple[float, float, float]] = Field(
        description="(x_m, y_m, heading_deg)"
    )
    body_radius_m: float = Field(description="of the robots and of the moving obstacles")
    sensor_poses: list[tuple[float, float, float]] = Field(
        description="IR sensors in the robot frame: (x_m forward, y_m left, heading_rad)"
    )
    sensor_range_m: float
    sensor_aperture_rad: float
    moving_obstacle_sensors: int = Field(description="moving obstacles carry the first n sensors")


class ExtendIn(BaseModel):
    """The body of ``POST /experiments/{id}/extend``."""

    model_config = ConfigDict(extra="forbid")

    generations: int = Field(
        ge=1,
        le=20_000,
        description="the new total of generations (more than the stored spec's "
        "ga.generations); the stored spec's ga.generations becomes this number",
    )


class SpecCheckOut(BaseModel):
    spec: dict[str, Any] = Field(description="the validated spec with its defaults filled in")
    robot_steps: int = Field(
        description="population x generations x copies x steps: an upper bound of the "
        "robot-steps evaluated, since robots may die early"
    )
    cpu_core_hours: float = Field(
        description="robot_steps / robot_steps_per_core_s in hours: the most CPU time the run "
        "can take"
    )
    robot_steps_per_core_s: float = Field(
        description="the throughput the estimate assumes (UMEVO_ROBOT_STEPS_PER_CORE_S)"
    )
