"""Whether a Redis URL names this host: then only this machine's processes can reach it (as
long as that Redis listens on loopback alone, its default), and a worker's name is a claim
made by one of this host's users, whom the operator already trusts."""

from __future__ import annotations

import ipaddress
from urllib.parse import urlsplit

_LOCAL_NAMES = frozenset({"localhost", "localhost.localdomain", "ip6-localhost"})


def local(redis_url: str) -> bool:
    """True for a unix socket (``unix://``) or a loopback host (``localhost``, 127.0.0.0/8,
    ``::1``); False for any other host, a name that could resolve anywhere included."""
    parts = urlsplit(redis_url)
    if parts.scheme == "unix":
        return True
    host = (parts.hostname or "").lower()
    if host in _LOCAL_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
