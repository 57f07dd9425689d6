"""The experiment spec: everything a run is a pure function of, validated and bounded.

The server and the CLI accept exactly this model (JSON or YAML); unknown fields are refused,
and every resource a spec can ask for has an upper bound.
"""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, field_validator, model_validator

from core.behaviours.params import BehaviourParams
from core.behaviours.registry import BEHAVIOURS, behaviour
from core.fields import Line, SpecModel
from core.ga.config import GAConfig
from core.search.config import FULL_COVARIANCE_MAX_GENES, SearchSpec, is_default_search
from core.sim.arena import Arena, default_arena

MAX_GENES = 10_000
MAX_SEED = 2**63 - 1
#: The models kernel 1 implements (the first and second editions'); it refuses the others.
KERNEL_1_CHARGING = ("at_rest", "while_moving")
KERNEL_1_TASK_CREDIT = ("own_motion", "path")


class OrganiserSpec(SpecModel):
    """Which behaviours the utility-manifold organiser arbitrates, and the polynomial degree."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    behaviours: tuple[str, ...] = Field(
        default=("B1.1", "B2.1", "B3.1", "B4.1"),
        min_length=1,
        max_length=len(BEHAVIOURS),
        description="available behaviour implementations (paper codes), at least one task one",
    )
    zero_utility: str | None = Field(
        default="auto",
        description="behaviour whose utility is fixed at 0; 'auto' = the first charging one "
        "available (the paper's choice), null = none",
    )
    degree: int = Field(default=2, ge=1, le=4, description="polynomial degree P")
    rate_encoding: Literal["linear", "log"] = Field(
        default="linear",
        description="gene b3 is |b3| ('linear', first edition) or ln|b3| ('log', initialised "
        "so time constants span dt .. T); see docs/MODEL.md 'Search options'",
    )
    variable_scaling: Literal["none", "normalised"] = Field(
        default="none",
        description="affine map of the sensors and E before the polynomial: 'none' (first "
        "edition) or 'normalised' (sensors x 16, E -> 4 E - 3); same function class",
    )

    @field_validator("behaviours")
    @classmethod
    def _known_unique_with_task(cls, codes: tuple[str, ...]) -> tuple[str, ...]:
        for code in codes:
            behaviour(code)  # raises with the list of known codes
        if len(set(codes)) != len(codes):
            raise ValueError(f"behaviours {list(codes)} lists a behaviour twice; list each once")
        if not any(BEHAVIOURS[c].is_task for c in codes):
            raise ValueError(
                f"behaviours {list(codes)} has no task behaviour, so nothing earns fitness; "
                "add B1.1 or B1.2"
            )
        return codes

    @model_validator(mode="after")
    def _resolve_zero_utility(self) -> OrganiserSpec:
        if self.zero_utility == "auto":
            charging = [c for c in self.behaviours if BEHAVIOURS[c].charges]
            object.__setattr__(self, "zero_utility", charging[0] if charging else None)
        elif self.zero_utility is not None and self.zero_utility not in self.behaviours:
            raise ValueError(
                f"zero_utility={self.zero_utility!r} is not among behaviours "
                f"{list(self.behaviours)}; pick one of them, 'auto' or null"
            )
        return self


class EvaluationSpec(SpecModel):
    """How one individual is evaluated (paper Sect. V-B, Table I)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    copies: int = Field(default=5, ge=1, le=64, description="N_e robots per individual")
    steps: int = Field(default=2000, ge=1, le=100_000, description="T time steps")
    dt_s: float = Field(default=0.02, ge=0.001, le=0.1, description="step length, s")
    battery_life_s: float = Field(
        default=20.0, gt=0.0, le=1e6, description="T_B: a full battery lasts this long, s"
    )
    fitness_measure: Literal["sum", "min"] = Field(
        default="sum", description="combine copies by sum (measure I) or minimum (measure II)"
    )
    moving_obstacles: int | None = Field(
        default=None,
        ge=0,
        le=16,
        description="how many of the arena's moving obstacles; null = all",
    )
    charging: Literal["at_rest_no_drain", "at_rest", "while_moving"] = Field(
        default="at_rest_no_drain",
        description="when a charging behaviour gains energy: only on steps the robot is at "
        "rest, neither draining nor gaining before (third edition), the same but draining "
        "until at rest ('at_rest', second edition), or on every step it is active "
        "('while_moving', first edition)",
    )
    task_credit: Literal["own_motion_carried", "own_motion", "path"] = Field(
        default="own_motion_carried",
        description="what a task behaviour earns: the forward motion the task behaviours' own "
        "wheel references cause, their response carried through other behaviours' steps "
        "(third edition), the same restarted from rest at each activation ('own_motion', "
        "second edition), or the path length while it is active ('path', first edition)",
    )
    kernel: Literal[1, 2] = Field(
        default=2,
        description="the rollout kernel: 2 (robots in SIMD lanes, the default) or 1 (the "
        "kernel of experiments stored before it; they keep 1 and replay exactly); the two "
        "agree to rounding, not bit for bit (docs/PERFORMANCE.md)",
    )
    obstacles_avoid: Literal["arena", "robots"] = Field(
        default="arena",
        exclude_if=lambda value: value == "arena",
        description="what the moving obstacles' front sensors see and grazing turns them away "
        "from: the arena and each other ('arena', every edition so far), or the evaluated robot "
        "too ('robots': then each robot meets obstacles of its own); left out of the spec's dump "
        "at its default",
    )

    start_poses: Literal["arena", "drawn"] = Field(
        default="arena",
        exclude_if=lambda value: value == "arena",
        description="where the copies start: the arena's robot_starts, the same in every "
        "episode ('arena', the default; the field is then left out of the spec's dump), or "
        "poses drawn per episode from its seed anywhere in free space ('drawn', "
        "core/sim/starts.py; the third edition's broader validation)",
    )

    @model_validator(mode="after")
    def _avoidance_needs_kernel_2(self) -> EvaluationSpec:
        if self.obstacles_avoid == "robots" and self.kernel != 2:
            raise ValueError(
                "evaluation.obstacles_avoid 'robots' needs evaluation.kernel 2; kernel 1 only "
                "replays experiments stored before it: set kernel to 2 or obstacles_avoid to "
                "'arena'"
            )
        return self

    @model_validator(mode="after")
    def _kernel_1_runs_the_first_and_second_editions_only(self) -> EvaluationSpec:
        if self.kernel != 1:
            return self
        for name, value, choices in (
            ("charging", self.charging, KERNEL_1_CHARGING),
            ("task_credit", self.task_credit, KERNEL_1_TASK_CREDIT),
        ):
            if value not in choices:
                raise ValueError(
                    f"evaluation.{name}={value!r} is a third-edition model that kernel 1 does "
                    f"not implement (it runs experiments stored before kernel 2); use "
                    f"evaluation.kernel 2, or set evaluation.{name} to one of {list(choices)}"
                )
        return self


class ExperimentSpec(SpecModel):
    """One experiment. Every chromosome and fitness value is a pure function of this spec."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    name: Line = Field(default="experiment", min_length=1, max_length=120)
    seed: int = Field(default=0, ge=0, le=MAX_SEED)
    organiser: OrganiserSpec = Field(default_factory=OrganiserSpec)
    evaluation: EvaluationSpec = Field(default_factory=EvaluationSpec)
    ga: GAConfig = Field(default_factory=GAConfig)
    search: SearchSpec = Field(
        default_factory=SearchSpec,
        exclude_if=is_default_search,
        description="the search: the paper's GA (default; the section is then left out of "
        "the spec's dump) or CMA-ES",
    )
    behaviour: BehaviourParams = Field(default_factory=BehaviourParams)
    arena: Arena | None = Field(default=None, description="null = the built-in default arena")

    @model_validator(mode="after")
    def _fits_arena_and_genome_bounds(self) -> ExperimentSpec:
        arena = self.resolved_arena()
        starts = len(arena.robot_starts)
        if self.evaluation.start_poses == "arena" and self.evaluation.copies > starts:
            raise ValueError(
                f"evaluation.copies={self.evaluation.copies} exceeds the {starts} robot start "
                "poses of the arena; lower copies or add robot_starts"
            )
        moving = self.evaluation.moving_obstacles
        if moving is not None and moving > len(arena.moving_obstacle_starts):
            raise ValueError(
                f"evaluation.moving_obstacles={moving} exceeds the arena's "
                f"{len(arena.moving_obstacle_starts)} moving obstacle starts; lower it"
            )
        from core.evaluation.organiser import genome_layout  # late: avoids an import cycle

        n_genes = genome_layout(self.organiser).n_genes
        if n_genes > MAX_GENES:
            raise ValueError(
                f"the organiser needs {n_genes} genes, above the limit {MAX_GENES}; "
                "lower organiser.degree or use fewer behaviours"
            )
        seeded = self.ga.initial_chromosomes
        self._check_search(n_genes)
        if seeded and len(seeded[0]) != n_genes:
            raise ValueError(
                f"ga.initial_chromosomes have {len(seeded[0])} genes but this organiser needs "
                f"{n_genes}; seed chromosomes of the spec's layout (GET its layout for the map)"
            )
        return self

    def _check_search(self, n_genes: int) -> None:
        if self.search.algorithm != "cma-es":
            return
        if self.ga.initial_chromosomes:
            raise ValueError(
                f"ga.initial_chromosomes=<{len(self.ga.initial_chromosomes)} chromosomes> is "
                "set but search.algorithm='cma-es' starts from one mean, not a population; "
                "remove ga.initial_chromosomes or use search.algorithm 'ga'"
            )
        if self.search.cma.covariance == "full" and n_genes > FULL_COVARIANCE_MAX_GENES:
            raise ValueError(
                f"search.cma.covariance='full' needs an {n_genes} x {n_genes} covariance "
                f"matrix, above the limit of {FULL_COVARIANCE_MAX_GENES} genes; use "
                "'separable' or 'auto'"
            )

    def resolved_arena(self) -> Arena:
        return self.arena if self.arena is not None else default_arena()

    def robot_steps(self) -> int:
        """Evaluated robot-steps the whole run can take: its compute budget."""
        ga, ev = self.ga, self.evaluation
        return ga.population_size * ga.generations * ev.copies * ev.steps
