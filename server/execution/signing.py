"""Worker tokens and the signature over each result a worker sends.

An operator issues a worker identity (`umevo worker-token create NAME`); its token,
``<identity id>.<secret>``, is given to that worker only. The worker signs every message it
pushes (`sign`): an HMAC-SHA256, keyed with the secret, of the message's canonical JSON (keys
sorted, the signature left out), carried in the message with the identity's id. The
coordinator holds the secrets (in the database, never in Redis) and checks the signature
(`signed_by`) before it believes anything else the message says, so a result is known to come
from the identity it names, and a worker cannot take another name: a new identity needs the
operator.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import re
import secrets
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

IDENTITY_PREFIX = "wt-"
IDENTITY_PATTERN = re.compile(r"^wt-[0-9a-f]{16}$")
_SECRET_PATTERN = re.compile(r"^[A-Za-z0-9_-]{43}$")  # token_urlsafe(32)
SIGNATURE_FIELDS = ("identity", "signature")


@dataclass(frozen=True)
class WorkerToken:
    """A worker's credential: the identity id it signs as and the secret it signs with."""

    identity: str
    secret: str = field(repr=False)

    def __str__(self) -> str:
        return f"{self.identity}.{self.secret}"


def new_token() -> WorkerToken:
    """A fresh identity id and secret."""
    return WorkerToken(IDENTITY_PREFIX + secrets.token_hex(8), secrets.token_urlsafe(32))


def parse_token(text: str) -> WorkerToken:
    """The token in ``text`` (as `umevo worker-token create` printed it); ValueError naming
    the problem otherwise."""
    identity, dot, secret = text.strip().partition(".")
    if not dot or not IDENTITY_PATTERN.match(identity) or not _SECRET_PATTERN.match(secret):
        raise ValueError(
            "UMEVO_WORKER_TOKEN is not a worker token (expected 'wt-<16 hex digits>.<43 "
            "characters>', as `umevo worker-token create NAME` prints it); ask the operator "
            "for the token of this worker's identity"
        )
    return WorkerToken(identity, secret)


def canonical(message: Mapping[str, Any]) -> bytes:
    """The bytes a signature covers: the message as JSON with sorted keys, its signature left
    out. Floats are written as Python's repr, so a decoded message gives the same bytes."""
    body = {k: v for k, v in message.items() if k != "signature"}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def _mac(secret: str, message: Mapping[str, Any]) -> str:
    return hmac.new(secret.encode(), canonical(message), hashlib.sha256).hexdigest()


def sign(message: dict[str, Any], token: WorkerToken) -> dict[str, Any]:
    """``message`` with the token's identity and the signature over both."""
    signed = {**message, "identity": token.identity}
    signed["signature"] = _mac(token.secret, signed)
    return signed


def claimed_identity(raw: object) -> str | None:
    """The identity id a raw message names (unchecked), or None if it names none."""
    if not isinstance(raw, Mapping):
        return None
    identity = raw.get("identity")
    return identity if isinstance(identity, str) else None


def signed_by(raw: Mapping[str, Any], secret: str) -> bool:
    """Whether ``raw`` carries a valid signature made with ``secret``."""
    signature = raw.get("signature")
    if not isinstance(signature, str):
        return False
    try:
        expected = _mac(secret, raw)
    except (TypeError, ValueError):  # not JSON-encodable as signed: not signed
        return False
    return hmac.compare_digest(signature, expected)
