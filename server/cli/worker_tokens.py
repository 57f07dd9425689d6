"""`umevo worker-token create NAME | revoke NAME | list`: worker identities, issued by the
operator on the server's database (UMEVO_DATABASE_URL, or the embedded SQLite in
UMEVO_DATA_DIR).

A token is printed once, at its creation, and given to one worker (UMEVO_WORKER_TOKEN); the
database keeps its secret (the coordinator checks each result's signature with it), never
Redis. Once any identity exists, unsigned results are refused (UMEVO_WORKER_AUTH).
"""

from __future__ import annotations

import argparse
import re
import secrets
import sys
from typing import Any

from server.settings import get_settings

NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.@+-]{0,63}$")


class UsageError(ValueError):
    """Bad input to a worker-token command: exit 2 with the message."""


def check_identity_name(name: str) -> str:
    if not NAME_PATTERN.match(name):
        raise UsageError(
            f"worker identity name {name!r} is not allowed: use 1 to 64 letters, digits and "
            "._@+- starting with a letter or digit, e.g. lab-host-1"
        )
    return name


def _storage() -> Any:
    from server.cli.service import open_storage

    return open_storage(get_settings(), migrate=False)


def _create(args: argparse.Namespace) -> int:
    from server.execution.signing import new_token
    from server.storage import Conflict

    name = check_identity_name(args.name)
    token = new_token()
    storage = _storage()
    try:
        storage.add_worker_identity(token.identity, name, token.secret, secrets.token_hex(32))
    except Conflict as error:
        raise UsageError(f"{error}") from None
    finally:
        storage.close()
    print(f"worker identity {name} ({token.identity}) created. Its token, shown once:")
    print(f"  {token}")
    print("give it to that worker only, and start it with:")
    print(f"  UMEVO_WORKER_TOKEN={token} umevo worker")
    print("results not signed by an identity are now refused (UMEVO_WORKER_AUTH)")
    return 0


def _revoke(args: argparse.Namespace) -> int:
    from server.storage import NotFound

    storage = _storage()
    try:
        identity = storage.revoke_worker_identity(args.name)
    except NotFound:
        raise UsageError(
            f"no worker identity is named {args.name!r}; `umevo worker-token list` shows them"
        ) from None
    finally:
        storage.close()
    print(f"worker identity {identity.name} ({identity.id}) revoked: its results are refused")
    return 0


def _list(args: argparse.Namespace) -> int:
    storage = _storage()
    try:
        identities = storage.worker_identities()
    finally:
        storage.close()
    if not identities:
        print("no worker identities; `umevo worker-token create NAME` issues one")
        return 0
    print(f"{'NAME':<24} {'ID':<20} {'STATE':<12} {'VERIFIED':>8}  CREATED")
    for i in identities:
        print(
            f"{i.name:<24} {i.id:<20} {i.state:<12} {i.verified_batches:>8}  "
            f"{i.created_at:%Y-%m-%d %H:%M:%S}Z"
        )
        if i.quarantine_reason:
            print(f"  quarantined: {i.quarantine_reason}")
    return 0


def _guarded(handler: Any) -> Any:
    def run(args: argparse.Namespace) -> int:
        try:
            return int(handler(args))
        except UsageError as error:
            print(f"umevo: {error}", file=sys.stderr)
            return 2

    return run


def add_worker_token_commands(sub: Any) -> None:
    """Register ``umevo worker-token ...`` on the main parser's subparsers."""
    parser = sub.add_parser(
        "worker-token", help="worker identities: the credentials RQ workers sign results with"
    )
    actions = parser.add_subparsers(dest="worker_token_command", required=True)
    create = actions.add_parser("create", help="issue an identity NAME and print its token once")
    create.add_argument("name", help="the identity's name: letters, digits and ._@+-")
    create.set_defaults(handler=_guarded(_create))
    revoke = actions.add_parser("revoke", help="refuse the results of identity NAME from now on")
    revoke.add_argument(
        "name", help="the identity to revoke, as `umevo worker-token list` shows it"
    )
    revoke.set_defaults(handler=_guarded(_revoke))
    listing = actions.add_parser("list", help="every identity, its state and its record")
    listing.set_defaults(handler=_guarded(_list))
