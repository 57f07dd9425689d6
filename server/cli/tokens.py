"""`umevo token add USER`: a fresh per-user API token and its line for UMEVO_API_TOKENS_FILE.

The token is printed once and stored nowhere; the tokens file keeps only its SHA-256 hash, so
the file holds no secret. The server reads the file at start: restart it after adding a user.
"""

from __future__ import annotations

import argparse
import secrets
from pathlib import Path
from typing import Any

from server.api.token import check_user_name, hash_token, parse_tokens


def add_token_line(path: Path, user: str, line: str) -> None:
    """Append ``line`` to the tokens file at ``path`` (created if missing).

    The existing file must be valid and must not name ``user`` already (TokensFileError).
    """
    text = path.read_text(encoding="utf-8-sig") if path.exists() else ""
    for entry in parse_tokens(text, str(path)):
        if entry.user == user:
            raise ValueError(
                f"{path} line {entry.line} already gives {user!r} a token; delete that line "
                "first to replace it"
            )
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a", encoding="utf-8") as handle:
        if text and not text.endswith("\n"):
            handle.write("\n")
        handle.write(line + "\n")


def _add(args: argparse.Namespace) -> int:
    user = check_user_name(args.user)
    token = secrets.token_urlsafe(32)
    line = f"{user}: {hash_token(token)}"
    if args.file is not None:
        add_token_line(Path(args.file).expanduser(), user, line)
    print(f"token for {user} (shown once, stored nowhere; give it to {user}):")
    print(f"  {token}")
    if args.file is not None:
        print(f"added to {args.file}; restart the server to use it:")
    else:
        print("add this line to the file UMEVO_API_TOKENS_FILE names, then restart the server:")
    print(f"  {line}")
    return 0


def add_token_commands(sub: Any) -> None:
    """Register ``umevo token ...`` on the main parser's subparsers."""
    token = sub.add_parser("token", help="per-user API tokens for UMEVO_API_TOKENS_FILE")
    actions = token.add_subparsers(dest="token_command", required=True)
    add = actions.add_parser(
        "add", help="make a fresh token for USER; print it and its line for the tokens file"
    )
    add.add_argument("user", help="the user's name: letters, digits and ._@+-")
    add.add_argument(
        "--file", help="append the line to this tokens file (created if missing)", default=None
    )
    add.set_defaults(handler=_add)
