"""The API's bearer token: from ``UMEVO_API_TOKEN``, else generated once into ``data_dir``.

No FastAPI here, so the remote CLI can find the token of a local server cheaply.
"""

from __future__ import annotations

import logging
import os
import secrets
import stat
from pathlib import Path

TOKEN_FILENAME = "api-token"
#: The identity of the one token the server knows; stored as the experiments' owner.
DEFAULT_IDENTITY = "default"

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
