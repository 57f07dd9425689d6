"""Worker identities and earned trust: who a result comes from is decided by its signature,
never by what it claims, and how much of a batch is re-evaluated by the identity's record."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from server.coordinator.trust import Identities, Sender, TrustSchedule
from server.execution.signing import new_token, parse_token, sign, signed_by
from server.storage import SqlStorage, migrate
from server.storage.records import QUARANTINED_WORKER
from server.storage.trust_records import UNAUTHENTICATED

KEY = bytes(range(32))
MESSAGE: dict[str, Any] = {
    "experiment_id": "exp-1",
    "generation": 3,
    "batch": 1,
    "worker": "host:12",
    "results": [{"index": 2, "fitness": 0.1 + 0.2, "copy_fitness": [1e-300, 3.5]}],
}


def _storage(tmp_path: Path) -> SqlStorage:
    url = f"sqlite:///{tmp_path / 'db.sqlite'}"
    migrate.upgrade(url)
    return SqlStorage.from_url(url)


def _issue(storage: SqlStorage, name: str) -> Any:
    token = new_token()
    storage.add_worker_identity(token.identity, name, token.secret, KEY.hex())
    return token


def test_a_signature_covers_every_field_and_survives_a_json_round_trip() -> None:
    import json

    token = new_token()
    signed = json.loads(json.dumps(sign(MESSAGE, token)))
    assert signed["identity"] == token.identity
    assert signed_by(signed, token.secret)
    assert not signed_by(signed, new_token().secret)
    lowered = json.loads(json.dumps(signed))
    lowered["results"][0]["fitness"] = 0.3
    assert not signed_by(lowered, token.secret)
    assert not signed_by(signed | {"worker": "someone-else:1"}, token.secret)
    assert not signed_by(MESSAGE, token.secret)  # unsigned


def test_a_token_parses_back_and_a_mangled_one_names_the_fix() -> None:
    token = new_token()
    assert parse_token(f" {token}\n") == token
    with pytest.raises(ValueError, match="umevo worker-token create NAME"):
        parse_token("alice")
    with pytest.raises(ValueError, match="UMEVO_WORKER_TOKEN"):
        parse_token(f"{token.identity}.short")


def test_without_identities_an_unsigned_result_goes_by_its_claimed_name(tmp_path: Path) -> None:
    identities = Identities(_storage(tmp_path))
    assert identities.authenticate(MESSAGE) == Sender("host:12")


def test_once_an_identity_exists_unsigned_and_made_up_identities_are_refused(
    tmp_path: Path,
) -> None:
    storage = _storage(tmp_path)
    token = _issue(storage, "alice")
    identities = Identities(storage)
    unsigned = identities.authenticate(MESSAGE)
    assert isinstance(unsigned, str) and unsigned.startswith(UNAUTHENTICATED)
    assert "UMEVO_WORKER_TOKEN" in unsigned
    invented = identities.authenticate(sign(MESSAGE, new_token()))
    assert isinstance(invented, str) and "no worker identity" in invented
    forged = sign(MESSAGE, type(token)(token.identity, new_token().secret))
    refused = identities.authenticate(forged)
    assert isinstance(refused, str) and "signature does not match identity 'alice'" in refused
    sender = identities.authenticate(sign(MESSAGE, token) | {})
    assert isinstance(sender, Sender)
    assert (sender.name, sender.identity_id) == ("alice", token.identity)


def test_required_refuses_unsigned_results_before_any_identity_exists(tmp_path: Path) -> None:
    refused = Identities(_storage(tmp_path), "required").authenticate(MESSAGE)
    assert isinstance(refused, str) and refused.startswith(UNAUTHENTICATED)


def test_a_quarantined_or_revoked_identity_is_refused_and_a_new_one_needs_the_operator(
    tmp_path: Path,
) -> None:
    storage = _storage(tmp_path)
    alice, mallory = _issue(storage, "alice"), _issue(storage, "mallory")
    identities = Identities(storage)
    sender = identities.authenticate(sign(MESSAGE, mallory))
    assert isinstance(sender, Sender)
    identities.quarantine(sender, "verification failed: a lie", trust_cap=4)
    refused = identities.authenticate(sign(MESSAGE, mallory))
    assert isinstance(refused, str) and refused.startswith(f"{QUARANTINED_WORKER} 'mallory'")
    assert identities.quarantine_version == 1
    storage.revoke_worker_identity("alice")
    fresh = Identities(storage)  # another coordinator sees both from storage
    revoked = fresh.authenticate(sign(MESSAGE, alice))
    assert isinstance(revoked, str) and "'alice' was revoked" in revoked
    # The only way to another identity is the operator's: a name is never issued twice.
    from server.storage import Conflict

    with pytest.raises(Conflict, match="choose another name"):
        _issue(storage, "mallory")


def test_probation_checks_every_individual_then_the_share_falls_with_the_record() -> None:
    schedule = TrustSchedule(probation=4, floor=0.05)
    assert [schedule.share(n) for n in (0, 3)] == [1.0, 1.0]
    assert schedule.share(4) == pytest.approx(0.8)
    assert schedule.share(39) == pytest.approx(0.1)
    assert schedule.share(10_000) == 0.05
    newcomer = Sender("new", "wt-1", 0, KEY)
    assert schedule.positions("umevo-e-g0-b0-a1", newcomer, 5) == (0, 1, 2, 3, 4)
    for n, want in ((4, 0.8), (39, 0.1), (10_000, 0.05)):
        sender = Sender("old", "wt-1", n, KEY)
        drawn = [schedule.positions(f"umevo-e-g{g}-b0-a1", sender, 5) for g in range(4000)]
        share = sum(1 for d in drawn if d) / len(drawn)
        assert want * 0.85 < share < want * 1.15
        assert {len(d) for d in drawn} == {0, 1}


def test_draws_are_a_pure_function_of_the_stored_key_record_and_job() -> None:
    schedule = TrustSchedule(probation=1, floor=0.2)
    jobs = [f"umevo-e-g{g}-b0-a1" for g in range(300)]
    one = Sender("w", "wt-1", 7, KEY)
    again = [schedule.positions(j, Sender("w", "wt-1", 7, KEY), 9) for j in jobs]
    assert [schedule.positions(j, one, 9) for j in jobs] == again
    other_key = [schedule.positions(j, Sender("w", "wt-1", 7, b"y" * 32), 9) for j in jobs]
    assert other_key != again


def test_a_mismatch_caps_every_identitys_record_so_checks_rise_again(tmp_path: Path) -> None:
    storage = _storage(tmp_path)
    alice, mallory = _issue(storage, "alice"), _issue(storage, "mallory")
    for _ in range(30):
        storage.record_verified_batch(alice.identity)
    identities = Identities(storage)
    sender = identities.authenticate(sign(MESSAGE, mallory))
    assert isinstance(sender, Sender)
    identities.quarantine(sender, "verification failed", trust_cap=4)
    record = {i.name: i.verified_batches for i in storage.worker_identities()}
    assert record == {"alice": 4, "mallory": 0}
    assert TrustSchedule(4).share(record["alice"]) > TrustSchedule(4).share(30)
