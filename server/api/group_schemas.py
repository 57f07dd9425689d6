"""Response and request models of sweeps (groups of experiments) and of experiment labels."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pydantic.config import JsonDict

from server.api.schemas import ExperimentSummary
from server.storage.group_records import MAX_NOTE_CHARS, MAX_TAGS, TAG_PATTERN, check_tag

_TAGS_SCHEMA: JsonDict = {"items": {"type": "string", "pattern": f"^{TAG_PATTERN.pattern}$"}}


class LabelsIn(BaseModel):
    """``PATCH /experiments/{id}``: each field given changes that label; the rest stay."""

    model_config = ConfigDict(extra="forbid")
    add_tags: list[str] = Field(
        default_factory=list,
        max_length=MAX_TAGS,
        description="tags to add: 1-64 letters, digits or _ . : / + -, e.g. 'baseline'",
        json_schema_extra=_TAGS_SCHEMA,
    )
    remove_tags: list[str] = Field(
        default_factory=list,
        max_length=MAX_TAGS,
        description="tags to remove",
        json_schema_extra=_TAGS_SCHEMA,
    )
    note: str | None = Field(
        default=None, max_length=MAX_NOTE_CHARS, description='the note; "" clears it'
    )
    archived: bool | None = Field(
        default=None,
        description="true hides it from the default list (GET /experiments?archived=any "
        "shows it); false brings it back",
    )

    @field_validator("add_tags", "remove_tags")
    @classmethod
    def _tags(cls, tags: list[str]) -> list[str]:
        return [check_tag(tag) for tag in tags]  # its ValueError names the tag and the rule


class LabelsOut(BaseModel):
    id: str
    tags: list[str]
    note: str | None
    archived: bool
    archived_at: datetime | None
    group_id: str | None


class DeletedOut(BaseModel):
    id: str
    deleted: bool = True
    rows: dict[str, int] = Field(description="the rows removed, per table")


class SweepCheckOut(BaseModel):
    """What a sweep expands to and costs (``POST /sweeps/validate``); nothing stored."""

    name: str
    experiments: int = Field(description="configurations x seeds")
    configurations: int
    seeds: list[int]
    fields: list[str] = Field(description="the grid's fields, in order")
    names: list[str] = Field(description="each experiment's name, in grid order")
    robot_steps: int = Field(description="summed over the experiments: an upper bound")
    cpu_core_hours: float
    robot_steps_per_core_s: float


class ConfigurationOut(BaseModel):
    index: int
    configuration: dict[str, Any] = Field(description="grid field -> its value here")
    label: str = Field(description="e.g. 'ga.mutation_sigma=0.05, organiser.degree=1'")
    experiment_ids: list[str] = Field(description="one per seed, in seed order")


class MemberOut(BaseModel):
    position: int
    configuration_index: int
    configuration: dict[str, Any]
    seed: int
    experiment: ExperimentSummary | None = Field(
        description="null if the experiment was deleted meanwhile"
    )


class SweepSummary(BaseModel):
    id: str
    name: str
    owner: str | None
    created_at: datetime
    fields: list[str]
    seeds: list[int]
    experiment_count: int
    configuration_count: int
    statuses: dict[str, int] = Field(description="how many experiments are in each status")


class SweepOut(SweepSummary):
    definition: dict[str, Any] = Field(description="the base spec and the sweep section")
    configurations: list[ConfigurationOut] = Field(description="in grid order")
    members: list[MemberOut] = Field(description="every experiment, in grid order")


class SweepPageOut(BaseModel):
    items: list[SweepSummary]
    total: int
    limit: int
    offset: int
