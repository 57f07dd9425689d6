"""Which deployments take a worker's name as a claim: only one whose Redis only this host can
reach (`UMEVO_WORKER_AUTH=auto`, the default), or one whose operator says so (`names`); with
a Redis other machines can reach, every RQ result must be signed by an issued identity."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.coordinator.background import config_from, worker_auth
from server.coordinator.redis_host import local
from server.coordinator.trust import Identities, Sender
from server.settings import Settings
from server.storage.trust_records import UNAUTHENTICATED
from tests.server.coordinator.test_trust import MESSAGE, _storage

REMOTE = [
    "redis://redis/0",  # docker compose's service name
    "redis://10.0.0.5/0",
    "rediss://:pw@cache.example.org:6380/0",
    "redis://0.0.0.0/0",
    "redis://[2001:db8::1]/0",
    "redis://127.0.0.1.nip.io/0",  # a name that resolves anywhere is not loopback
]
LOCAL = [
    "redis://127.0.0.1/0",
    "redis://localhost/0",
    "redis://:secret@127.0.0.2:6380/0",
    "redis://[::1]/0",
    "unix:///run/redis/redis.sock?db=0",
]


@pytest.mark.parametrize("url", LOCAL)
def test_a_loopback_or_unix_socket_redis_is_this_hosts(url: str) -> None:
    assert local(url)


@pytest.mark.parametrize("url", REMOTE)
def test_any_other_redis_host_may_be_reached_from_other_machines(url: str) -> None:
    assert not local(url)


@pytest.mark.parametrize("url", REMOTE)
def test_auto_requires_signed_results_when_workers_can_be_on_other_machines(url: str) -> None:
    assert worker_auth("auto", url) == "required"
    assert config_from(Settings(redis_url=url)).worker_auth == "required"  # the default


@pytest.mark.parametrize("url", LOCAL)
def test_auto_takes_claimed_names_from_a_redis_only_this_host_reaches(url: str) -> None:
    assert worker_auth("auto", url) == "auto"


def test_required_and_names_are_what_the_operator_says_wherever_redis_is() -> None:
    for url in (*LOCAL, *REMOTE):
        assert worker_auth("required", url) == "required"
        assert worker_auth("names", url) == "auto"  # claimed names until an identity exists


def test_a_remote_redis_deployment_refuses_an_unsigned_result_with_no_identity_issued(
    tmp_path: Path,
) -> None:
    storage = _storage(tmp_path)
    assert storage.worker_identities() == ()
    mode = config_from(Settings(redis_url="redis://redis/0")).worker_auth
    refused = Identities(storage, mode).authenticate(MESSAGE)
    assert isinstance(refused, str) and refused.startswith(UNAUTHENTICATED)
    assert "umevo worker-token create" in refused and "UMEVO_WORKER_AUTH" in refused
    named = Identities(storage, worker_auth("auto", "redis://127.0.0.1/0"))
    assert named.authenticate(MESSAGE) == Sender("host:12")


def test_an_unknown_worker_auth_setting_is_refused_naming_the_choices() -> None:
    with pytest.raises(ValueError, match="names"):
        Settings(worker_auth="trusted")  # type: ignore[arg-type]
