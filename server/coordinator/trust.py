"""Who sent a result, and how much of it to re-evaluate: worker identities and earned trust.

`Identities` authenticates each raw result against the identities an operator issued
(`server.execution.signing`): a result signed by an active identity comes from it; one signed
by a revoked, unknown or quarantined identity, or with a signature that does not match, is
refused, and so is an unsigned one once identities are in use (``worker_auth``: "required",
or "auto" and any identity issued). Without identities (and in "auto"), an unsigned result is
taken under the worker name it claims, as before identities existed. A deployment's mode comes
from ``UMEVO_WORKER_AUTH`` and where Redis is (`background.worker_auth`): "required" whenever
workers on other machines could reach it.

`TrustSchedule` decides which individuals of an identity's batch to re-evaluate, from the
identity's record (``verified_batches``: its batches whose re-evaluation agreed): every
individual of its first ``probation`` batches, then one individual of a share of its batches
that falls with the record, ``probation / (record + 1)``, down to ``floor``. A mismatch
anywhere caps every identity's record at ``probation`` (`Storage.quarantine_identity`), so the
share rises again for all. The draw is an HMAC of the job id and the record, keyed with the
identity's ``verify_key``, which never leaves the database: a pure function of what is stored,
which a worker cannot predict.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from server.execution.signing import claimed_identity, signed_by
from server.storage import Storage
from server.storage.records import QUARANTINED_WORKER
from server.storage.trust_records import UNAUTHENTICATED, WorkerIdentity

log = logging.getLogger(__name__)

REFRESH_S = 2.0  # how soon another process's new identity, revocation or quarantine is seen
UNKNOWN_REFRESH_S = 0.5  # the soonest an unknown identity's result reads the identities again
DEFAULT_PROBATION = 4


@dataclass(frozen=True)
class Sender:
    """Who a result comes from: an identity (``identity_id`` set: authenticated) or, without
    identities, the worker name the result claims."""

    name: str
    identity_id: str | None = None
    verified_batches: int = 0
    verify_key: bytes = b""


@dataclass(frozen=True)
class TrustSchedule:
    """How much of an identity's batch to re-evaluate, from its record (module docstring)."""

    probation: int = DEFAULT_PROBATION
    floor: float = 0.05

    def __post_init__(self) -> None:
        if self.probation < 0:
            raise ValueError(f"probation={self.probation} must be 0 or more batches")
        if not 0.0 <= self.floor <= 1.0:
            raise ValueError(f"verify rate {self.floor!r} must be within 0..1 (0 turns it off)")

    def share(self, verified_batches: int) -> float:
        """The chance that a batch of an identity with this record is spot-checked."""
        if verified_batches < self.probation:
            return 1.0
        return max(self.floor, self.probation / (verified_batches + 1))

    def positions(self, job_id: str, sender: Sender, rows: int) -> tuple[int, ...]:
        """The positions (0..rows-1) of the batch to re-evaluate for the trust schedule."""
        n = sender.verified_batches
        if n < self.probation:
            return tuple(range(rows))
        digest = hmac.new(sender.verify_key, f"{job_id}\0{n}".encode(), hashlib.sha256).digest()
        if int.from_bytes(digest[:8], "big") / 2.0**64 >= self.share(n):
            return ()
        return (int.from_bytes(digest[8:16], "big") % rows,)


class Identities:
    """The worker identities as stored, read again every `REFRESH_S`."""

    def __init__(self, storage: Storage, mode: str = "auto") -> None:
        if mode not in ("auto", "required"):
            raise ValueError(f"worker_auth={mode!r} must be 'auto' or 'required'")
        self.storage = storage
        self.mode = mode
        self._by_id: dict[str, WorkerIdentity] = {}
        self._fresh_until = 0.0
        self._quarantined: frozenset[str] = frozenset()
        self._verified: dict[str, int] = {}  # batches verified here, not stored yet
        #: Moves whenever the set of quarantined identities grows: experiments look for
        #: generations that used their results unverified (`Storage.tainted_generation`).
        self.quarantine_version = 0

    def authenticate(self, raw: object) -> Sender | str:
        """The sender of ``raw``, or why its result must be refused (unauthenticated or
        quarantined)."""
        self._refresh()
        claimed = claimed_identity(raw)
        if claimed is None:
            if self._by_id:
                return (
                    f"{UNAUTHENTICATED}: the result is not signed by a worker identity, and "
                    "identities are in use; start the worker with the UMEVO_WORKER_TOKEN that "
                    "`umevo worker-token create NAME` printed"
                )
            if self.mode == "required":
                return (
                    f"{UNAUTHENTICATED}: the result is not signed by a worker identity, and "
                    "this server requires one (UMEVO_WORKER_AUTH=required, or auto with a Redis "
                    "that other machines can reach); issue one with `umevo worker-token create "
                    "NAME` and start the worker with the UMEVO_WORKER_TOKEN it prints"
                )
            worker = raw.get("worker") if isinstance(raw, Mapping) else None
            return Sender(worker if isinstance(worker, str) and worker else "unnamed")
        identity = self._by_id.get(claimed)
        if identity is None:
            self._refresh(at_most_every_s=UNKNOWN_REFRESH_S)
            identity = self._by_id.get(claimed)
        if identity is None:
            return (
                f"{UNAUTHENTICATED}: no worker identity {claimed[:64]!r} was issued; only the "
                "operator issues identities (`umevo worker-token create NAME`)"
            )
        assert isinstance(raw, Mapping)
        if not signed_by(raw, identity.secret, getattr(raw, "text", None)):
            return (
                f"{UNAUTHENTICATED}: the signature does not match identity {identity.name!r}; "
                "the result was not signed with its token"
            )
        if identity.revoked_at is not None:
            return f"{UNAUTHENTICATED}: identity {identity.name!r} was revoked"
        if identity.quarantined_at is not None:
            return (
                f"{QUARANTINED_WORKER} {identity.name!r}: its results are refused since "
                f"{identity.quarantine_reason}"
            )
        return Sender(
            identity.name,
            identity.id,
            identity.verified_batches,
            bytes.fromhex(identity.verify_key),
        )

    def all(self) -> tuple[WorkerIdentity, ...]:
        """Every identity as last read."""
        self._refresh()
        return tuple(self._by_id.values())

    def refreshed_version(self) -> int:
        """`quarantine_version` after reading the identities again if they are due."""
        self._refresh()
        return self.quarantine_version

    def by_name(self, name: str) -> WorkerIdentity | None:
        """The identity called ``name`` as last read, if any."""
        self._refresh()
        return next((i for i in self._by_id.values() if i.name == name), None)

    def quarantine(self, sender: Sender, reason: str, trust_cap: int) -> None:
        """Quarantine the sender's identity everywhere, at once in this process too."""
        assert sender.identity_id is not None
        self._verified = {}  # every record is capped now
        self.storage.quarantine_identity(sender.identity_id, reason, trust_cap=trust_cap)
        self._fresh_until = 0.0
        self._refresh()

    def verified(self, sender: Sender) -> None:
        """One more verified batch on the sender's record: counted here at once, stored with
        the next provenance (`take_verified`; a crash loses at most those, which only means
        a few more checks)."""
        if sender.identity_id is None:
            return
        self._verified[sender.identity_id] = self._verified.get(sender.identity_id, 0) + 1
        cached = self._by_id.get(sender.identity_id)
        if cached is not None:  # the next draw counts it, without waiting for a refresh
            self._by_id[cached.id] = dataclasses.replace(
                cached, verified_batches=cached.verified_batches + 1
            )

    def take_verified(self) -> dict[str, int]:
        """The verified batches counted since the last call, per identity id, to store."""
        taken, self._verified = self._verified, {}
        return taken

    def _refresh(self, at_most_every_s: float | None = None) -> None:
        now = time.monotonic()
        if at_most_every_s is not None:
            if now < self._fresh_until - REFRESH_S + at_most_every_s:
                return
        elif now < self._fresh_until:
            return
        identities: Any = self.storage.worker_identities()
        # Batches verified here but not stored yet still count.
        self._by_id = {
            i.id: dataclasses.replace(
                i, verified_batches=i.verified_batches + self._verified.get(i.id, 0)
            )
            for i in identities
        }
        self._fresh_until = now + REFRESH_S
        quarantined = frozenset(i.id for i in identities if i.quarantined_at is not None)
        if quarantined - self._quarantined:
            self.quarantine_version += 1
        self._quarantined = quarantined
