"""Worker tokens and the signature over each result a worker sends.

An operator issues a worker identity (`umevo worker-token create NAME`); its token,
``<identity id>.<secret>``, is given to that worker only. The worker signs every message it
pushes (`sign`): an HMAC-SHA256, keyed with the secret, of the message's JSON text up to the
signature, which comes last, carried in the message with the identity's id. The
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


def encode(message: Mapping[str, Any]) -> bytes:
    """The JSON text workers push (compact, keys in their order, finite numbers only)."""
    return json.dumps(message, separators=(",", ":"), allow_nan=False).encode()


def _mac(secret: str, body: bytes) -> str:
    return hmac.new(secret.encode(), body, hashlib.sha256).hexdigest()


def sign(message: dict[str, Any], token: WorkerToken) -> dict[str, Any]:
    """``message`` with the token's identity and, last, the signature over the JSON text of
    everything before it (`encode`): pushed as `encode` writes it, the text signed is the
    pushed text up to its signature."""
    signed = {k: v for k, v in message.items() if k not in SIGNATURE_FIELDS}
    signed["identity"] = token.identity
    signed["signature"] = _mac(token.secret, encode(signed))
    return signed


def claimed_identity(raw: object) -> str | None:
    """The identity id a raw message names (unchecked), or None if it names none."""
    if not isinstance(raw, Mapping):
        return None
    identity = raw.get("identity")
    return identity if isinstance(identity, str) else None


def signed_by(raw: Mapping[str, Any], secret: str, text: bytes | None = None) -> bool:
    """Whether ``raw`` carries a valid signature made with ``secret``. ``text``: the JSON text
    ``raw`` was decoded from, if known: the signature is then checked over its bytes as they
    came (no encoding again); otherwise over ``raw`` encoded again, which gives the same text
    (JSON keeps the keys' order, and floats round-trip exactly)."""
    signature = raw.get("signature")
    if not isinstance(signature, str) or len(signature) != 64:
        return False
    suffix = f',"signature":"{signature}"}}'.encode()
    if text is not None and text.endswith(suffix):
        body = text[: -len(suffix)] + b"}"
    else:
        try:
            body = encode({k: v for k, v in raw.items() if k != "signature"})
        except (TypeError, ValueError):  # not JSON-encodable as signed: not signed
            return False
    return hmac.compare_digest(signature, _mac(secret, body))
