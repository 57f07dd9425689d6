"""Service settings: one pydantic-settings class read from UMEVO_* environment variables.

`get_settings()` is cached; nothing is built at import time. Limits bound what a spec may ask
for on this server, on top of the spec's own hard bounds.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="UMEVO_", extra="ignore")

    data_dir: Path = Field(
        default=Path("data"), description="SQLite file and the API token live here"
    )
    database_url: str | None = Field(
        default=None, description="SQLAlchemy URL; default SQLite in data_dir"
    )
    redis_url: str | None = Field(default=None, description="set to dispatch to RQ workers")
    queue: str = Field(default="umevo", description="RQ queue name")
    workers: int = Field(
        default_factory=lambda: os.cpu_count() or 1,
        ge=0,
        le=256,
        description="local evaluation processes when redis_url is unset",
    )
    evaluation_nice: int = Field(
        default=10,
        ge=0,
        le=19,
        description="how much lower than the server's the priority (niceness) of its local "
        "evaluation processes is: they yield the cores to the server's own work (answering "
        "the API, the coordinator) and take the rest; 0: the server's priority. Never changes "
        "results",
    )
    batch_size: int | None = Field(
        default=None,
        ge=1,
        le=10_000,
        description="chromosomes per evaluation job; unset: population x running "
        "experiments / live workers (each experiment's share of the workers)",
    )
    coordinator_max_experiments: int | None = Field(
        default=None,
        ge=1,
        le=100_000,
        description="experiments one coordinator advances at once; unset: all it can lease. "
        "With several coordinators on one database, set about experiments / coordinators so "
        "that they share a study (docs/SCALING.md)",
    )
    task_timeout_s: float = Field(
        default=6.0, gt=0, le=86_400, description="minimum deadline of a dispatched job"
    )
    verify_rate: float = Field(
        default=0.05,
        ge=0,
        le=1,
        description="share of each RQ worker's batches the coordinator spot-checks by "
        "re-evaluating one individual (besides every would-be best so far); 0: no spot checks",
    )
    verify_probation_batches: int = Field(
        default=4,
        ge=0,
        le=10_000,
        description="a new worker identity's first batches, every individual of which the "
        "coordinator re-evaluates; after them the share checked falls with the identity's "
        "record of verified batches, down to verify_rate",
    )
    worker_auth: Literal["auto", "required", "names"] = Field(
        default="auto",
        description="'required': refuse every RQ result not signed by a worker identity "
        "(umevo worker-token create); 'auto': required unless UMEVO_REDIS_URL names this host "
        "(loopback or a unix socket: workers of this machine only), and there required once "
        "any identity has been issued; 'names': take unsigned results under the worker names "
        "they claim until an identity is issued, wherever Redis is",
    )
    worker_token: SecretStr | None = Field(
        default=None,
        description="umevo worker: the token of this worker's identity (umevo worker-token "
        "create NAME prints it); its results are signed with it",
    )
    lease_ttl_s: float = Field(
        default=15.0, gt=0, le=3_600, description="coordinator lease per experiment"
    )
    worker_heartbeat_s: float = Field(
        default=0.5,
        gt=0,
        le=60,
        description="how often an RQ worker beats its heartbeat; it counts as dead (gone from "
        "/workers, its batch re-dispatched) 3 beats after its last",
    )
    worker_redis_give_up_s: float = Field(
        default=300.0,
        ge=0,
        le=7 * 86_400,
        description="how long an RQ worker keeps trying to reach Redis (at start, or after "
        "losing it) before it exits with status 69 and a message naming the URL and the fix; "
        "0: it never gives up",
    )
    poll_interval_s: float = Field(default=0.05, gt=0, le=10, description="coordinator result poll")
    write_behind_s: float = Field(
        default=0.5,
        ge=0,
        le=60,
        description="how long the coordinator may hold a valid result that does not complete "
        "its generation, to write it with the generation's boundary (one transaction per "
        "generation); 0: each result is written as it arrives. A coordinator killed meanwhile "
        "loses what it holds: those batches go out again at their deadlines",
    )
    max_population: int = Field(default=2_000, ge=2, le=10_000)
    max_generations: int = Field(default=20_000, ge=1, le=20_000)
    max_copies: int = Field(default=32, ge=1, le=64)
    max_steps: int = Field(default=100_000, ge=1, le=100_000)
    max_robot_steps: int = Field(
        default=10**12, ge=1, description="population*generations*copies*steps"
    )
    max_sweep_experiments: int = Field(
        default=100,
        ge=1,
        le=10_000,
        description="most experiments one sweep (its grid x its seeds) may expand to",
    )
    robot_steps_per_core_s: float = Field(
        default=1.8e6,
        gt=0,
        le=1e12,
        description="evaluated robot-steps one core runs per second (umevo bench evaluate); "
        "turns a spec's robot-steps into its estimated CPU core-hours",
    )
    confirm_core_hours: float = Field(
        default=1.0,
        ge=0,
        description="umevo run/submit refuse a spec estimated above this many CPU core-hours "
        "unless given --yes; POST /experiments answers 428 unless sent 'Confirm-Compute: yes'",
    )
    quota_experiments: int = Field(
        default=20,
        ge=0,
        le=1_000_000,
        description="unfinished experiments (queued, running, paused) one user's token may "
        "have at once (429 above it); the administrator's token is not limited; 0: no quota",
    )
    quota_core_hours: float = Field(
        default=200.0,
        ge=0,
        le=1e9,
        description="estimated CPU core-hours one user's token may have in flight: the "
        "generations its unfinished experiments have left (429 above it); the "
        "administrator's token is not limited; 0: no quota",
    )
    max_body_bytes: int = Field(
        default=1_000_000, ge=1_000, description="largest accepted request body"
    )
    api_token: str | None = Field(
        default=None, description="bearer token for writes; generated if unset"
    )
    api_tokens_file: Path | None = Field(
        default=None,
        description="per-user tokens: lines 'USER: sha256:HEX' (docs/API.md); the api_token "
        "stays the administrator's",
    )
    auth_reads: bool = Field(default=False, description="also require the token for reads")
    cors_origins: list[str] = Field(default_factory=list, description="CORS off unless listed")
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65_535)
    keep_alive_s: int = Field(
        default=75,
        ge=1,
        le=3_600,
        description="seconds `umevo serve` keeps an idle HTTP connection open; above the idle "
        "expiry of client pools and proxies (httpx 5 s, aiohttp 15 s, nginx upstream and AWS "
        "ALB 60 s), so that a client never reuses a connection just as the server closes it",
    )

    @field_validator("database_url")
    @classmethod
    def _no_blank_url(cls, value: str | None) -> str | None:
        return value or None

    @field_validator("api_tokens_file", mode="before")
    @classmethod
    def _no_blank_path(cls, value: object) -> object:
        return None if isinstance(value, str) and not value.strip() else value

    def resolved_database_url(self) -> str:
        from server.storage import sqlite_url_for

        return self.database_url or sqlite_url_for(self.data_dir)

    @property
    def embedded(self) -> bool:
        """True for the no-services default: SQLite and local processes."""
        return self.database_url is None and self.redis_url is None


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()
