"""Who holds a coordinator's leases, so that a restarted process of the same deployment
takes its own experiments back at once instead of waiting its old leases out.

A lease holder's name is ``host:pid:nonce``: unique to one process, so two live coordinators
never share one. A process of a deployment (`umevo serve`, `umevo coordinator`) also claims
the deployment's lock, ``coordinator.lock`` in its data directory: a POSIX record lock
(``lockf``) that the operating system releases when its process ends, however it ends
(SIGKILL included), and that a forked child does not hold. The lock file lists the names of
the processes that held it. Only a process that gets the lock may take over the leases of
those names, and only of names of this host: getting the lock proves that each of them has
ended, so none can still advance an experiment. A second live process of the deployment
does not get the lock; it works as any other coordinator, with leases that expire.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import logging
import os
import socket
import threading
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

log = logging.getLogger(__name__)

LOCK_NAME = "coordinator.lock"
REMEMBERED = 8  # names kept in the lock file (a takeover may have been cut short)

_held: set[Path] = set()  # lock files this process holds (lockf is per process, not per file)
_held_guard = threading.Lock()


def holder_name() -> str:
    """A lease holder name unique to this process: ``host:pid:nonce``."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


@dataclass
class Identity:
    """A coordinator's lease holder name, and the names of its deployment's ended earlier
    processes whose leases it may take over (none unless it holds the deployment's lock)."""

    owner: str
    predecessors: tuple[str, ...] = ()
    _lock: IO[str] | None = field(default=None, repr=False)
    _path: Path | None = field(default=None, repr=False)

    @property
    def holds_lock(self) -> bool:
        return self._lock is not None

    def release(self) -> None:
        """Give the deployment's lock up (a later process then takes over at once)."""
        if self._lock is None or self._path is None:
            return
        with _held_guard:
            self._lock.close()  # closing releases the lock
            _held.discard(self._path)
        self._lock = None


def claim_identity(data_dir: Path) -> Identity:
    """A fresh name; with the deployment's lock in ``data_dir`` also the names of its earlier
    processes on this host (all ended, since the lock was free). Without the lock (another
    live process holds it, or the folder is not writable) just the fresh name."""
    owner = holder_name()
    path = (data_dir / LOCK_NAME).resolve()
    with _held_guard:
        if path in _held:  # this process holds it already: never open a second descriptor
            return Identity(owner)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            handle = path.open("a+", encoding="utf-8")
        except OSError as exc:
            log.warning("no coordinator lock at %s (%s); leases expire as usual", path, exc)
            return Identity(owner)
        try:
            fcntl.lockf(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            log.info("another live coordinator holds %s; leases expire as usual", path)
            return Identity(owner)
        _held.add(path)
    handle.seek(0)
    earlier = _names(handle.read())
    host = owner.split(":", 1)[0]
    predecessors = tuple(n for n in earlier if n.split(":", 1)[0] == host)
    handle.seek(0)
    handle.truncate()
    handle.write(json.dumps([*earlier, owner][-REMEMBERED:]))
    handle.flush()
    os.fsync(handle.fileno())
    return Identity(owner, predecessors, handle, path)


def _names(text: str) -> list[str]:
    with contextlib.suppress(ValueError):
        value = json.loads(text)
        if isinstance(value, list):
            return [n for n in value if isinstance(n, str)]
    return []
