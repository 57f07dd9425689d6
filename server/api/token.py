"""The API's bearer tokens.

The server's own token comes from ``UMEVO_API_TOKEN``, else it is generated once into
``data_dir``; it is the administrator (identity ``"default"``), who may act on any experiment.
``UMEVO_API_TOKENS_FILE`` may add per-user tokens, stored as hashes only, one line per user::

    # comments and blank lines are ignored
    alice: sha256:<the 64 hex digits of sha256(alice's token)>
    bob:   sha256:<the 64 hex digits of sha256(bob's token)>   # bob's laptop

A token then maps to its user's name, which becomes the owner of what that token submits.

No FastAPI here, so the remote CLI can find the token of a local server cheaply.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import os
import re
import secrets
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

TOKEN_FILENAME = "api-token"
#: The identity of the server's own token (UMEVO_API_TOKEN or data_dir/api-token): the
#: administrator. Stored as the owner of what it submits; no user in a tokens file may take it.
DEFAULT_IDENTITY = "default"
ADMIN_IDENTITY = DEFAULT_IDENTITY
HASH_PREFIX = "sha256:"
_USER_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._@+-]{0,63}")
_HEX_DIGEST = re.compile(r"[0-9a-fA-F]{64}")
_LINE_FORMAT = "USER: sha256:HEX"

log = logging.getLogger("umevo.api")


def token_path(data_dir: Path) -> Path:
    return Path(data_dir).expanduser() / TOKEN_FILENAME


def read_token_file(data_dir: Path) -> str | None:
    """The token stored in ``data_dir``, or None when there is none (or it is empty)."""
    try:
        token = token_path(data_dir).read_text().strip()
    except OSError:
        return None
    return token or None


def ensure_token(data_dir: Path) -> str:
    """The token in ``data_dir/api-token``, creating it (mode 0600) on first use.

    Creation is exclusive, so two servers starting at once agree on one token.
    """
    path = token_path(data_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        stored = read_token_file(data_dir)
        if stored is None:
            raise RuntimeError(
                f"the API token file {path} is empty or unreadable; delete it to generate a "
                "new token, or set UMEVO_API_TOKEN"
            ) from None
        mode = stat.S_IMODE(path.stat().st_mode)
        if mode & 0o077:
            log.warning(
                "API token file %s is readable by others (mode %o); chmod 600 it", path, mode
            )
        log.info("API token: read from %s", path)
        return stored
    with os.fdopen(fd, "w") as handle:
        handle.write(token + "\n")
    log.warning(
        "API token: generated and stored in %s (mode 0600); clients send it as "
        "'Authorization: Bearer <token>'",
        path,
    )
    return token


# -- per-user tokens (UMEVO_API_TOKENS_FILE) ------------------------------------------------


class TokensFileError(ValueError):
    """A tokens file the server refuses; the message names the file, the line and the fix."""


@dataclass(frozen=True)
class UserToken:
    """One line of a tokens file: a user and the SHA-256 digest of their token."""

    user: str
    digest: bytes
    line: int
    source: str = "UMEVO_API_TOKENS_FILE"


def hash_token(token: str) -> str:
    """The tokens-file form of ``token``: ``sha256:`` and its hex SHA-256 digest."""
    return HASH_PREFIX + hashlib.sha256(token.encode()).hexdigest()


def is_admin(identity: str | None) -> bool:
    """True for the server's own token, which may act on every experiment."""
    return identity == ADMIN_IDENTITY


def check_user_name(user: str, where: str = "") -> str:
    """``user`` if it can name a tokens-file user; a :class:`TokensFileError` otherwise."""
    prefix = f"{where}: " if where else ""
    if not user:
        raise TokensFileError(f"{prefix}the user name is empty; write the line as '{_LINE_FORMAT}'")
    if _USER_NAME.fullmatch(user) is None:
        raise TokensFileError(
            f"{prefix}the user name {user!r} is not allowed; use 1 to 64 letters, digits and "
            "._@+- (starting with a letter or digit)"
        )
    if user == ADMIN_IDENTITY:
        raise TokensFileError(
            f"{prefix}the user name {user!r} is reserved for the server's own token "
            "(UMEVO_API_TOKEN or data_dir/api-token, the administrator); choose another name"
        )
    return user


def parse_tokens(text: str, source: str) -> list[UserToken]:
    """The users of a tokens file's text; every problem raises naming ``source`` and the line.

    Each non-blank line is ``USER: sha256:HEX`` (``#`` starts a comment). Refused: a line
    without ``:``, a bad or reserved user name, an empty token, a token given in plain text
    rather than as its hash, and a user or a token that appears twice.
    """
    users: list[UserToken] = []
    by_user: dict[str, UserToken] = {}
    by_digest: dict[bytes, UserToken] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"{source} line {number}"
        user, colon, value = line.partition(":")
        user, value = user.strip(), value.strip()
        if not colon or any(char.isspace() for char in user):
            raise TokensFileError(
                f"{where} is not '{_LINE_FORMAT}' (not quoted here: it may hold a secret); "
                "write one user per line, a colon, then the hash of their token (umevo token "
                "add USER prints the line)"
            )
        check_user_name(user, where)
        if not value:
            raise TokensFileError(
                f"{where}: the token of {user!r} is empty; give the hash of their token as "
                f"'{user}: sha256:HEX' (umevo token add {user} prints a fresh token and the line)"
            )
        hex_digest = value.removeprefix(HASH_PREFIX).strip()
        if not value.startswith(HASH_PREFIX) or _HEX_DIGEST.fullmatch(hex_digest) is None:
            raise TokensFileError(
                f"{where}: the token of {user!r} is not 'sha256:' and 64 hex digits; the file "
                "holds hashes, never tokens: replace the value with 'sha256:' and the digest "
                "`printf %s TOKEN | sha256sum` prints, or run "
                f"`umevo token add {user}` for a fresh token and its line"
            )
        entry = UserToken(user, bytes.fromhex(hex_digest), number, source)
        if user in by_user:
            raise TokensFileError(
                f"{where}: the user {user!r} appears again (first on line "
                f"{by_user[user].line}); keep one line per user"
            )
        if entry.digest in by_digest:
            first = by_digest[entry.digest]
            raise TokensFileError(
                f"{where}: {user!r} has the same token as {first.user!r} (line {first.line}); "
                "give each user a token of their own"
            )
        by_user[user] = by_digest[entry.digest] = entry
        users.append(entry)
    return users


def load_tokens_file(path: Path) -> list[UserToken]:
    """The users of the tokens file at ``path``; it must exist and name at least one user."""
    path = Path(path).expanduser()
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TokensFileError(
            f"UMEVO_API_TOKENS_FILE {path} does not exist; create it with one "
            f"'{_LINE_FORMAT}' line per user (umevo token add USER --file {path}), or unset "
            "UMEVO_API_TOKENS_FILE"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TokensFileError(
            f"UMEVO_API_TOKENS_FILE {path} cannot be read as UTF-8 text ({exc}); fix its "
            "permissions or contents"
        ) from None
    users = parse_tokens(text, str(path))
    if not users:
        raise TokensFileError(
            f"UMEVO_API_TOKENS_FILE {path} names no user; add '{_LINE_FORMAT}' lines "
            "(umevo token add USER prints one), or unset UMEVO_API_TOKENS_FILE"
        )
    return users


class TokenTable:
    """Which identity a bearer token stands for: the administrator's or a user's.

    Tokens are compared as SHA-256 digests with :func:`hmac.compare_digest`, against every
    entry whatever matched, so neither the answer time nor an early exit tells anything
    about how close a guess was or which entry it matched.
    """

    def __init__(self, admin_token: str, users: Sequence[UserToken] = ()) -> None:
        admin = hashlib.sha256(admin_token.encode()).digest()
        for entry in users:
            if hmac.compare_digest(entry.digest, admin):
                raise TokensFileError(
                    f"{entry.source} line {entry.line}: the token of {entry.user!r} is "
                    "the server's own token (UMEVO_API_TOKEN or data_dir/api-token, the "
                    f"administrator); give {entry.user!r} a token of their own"
                )
        self._entries = [(ADMIN_IDENTITY, admin), *((e.user, e.digest) for e in users)]
        self.per_user = bool(users)

    def identify(self, token: str) -> str | None:
        """The identity of ``token``, or None when it is nobody's."""
        digest = hashlib.sha256(token.encode()).digest()
        found: str | None = None
        for identity, expected in self._entries:
            if hmac.compare_digest(digest, expected):
                found = identity
        return found
