"""numba's on-disk cache, in a folder of its own for each version of core's source.

numba checks a cached function against the file it is defined in, and only that file: when
a kernel it calls (and has compiled into itself) changes in another file, it still loads
the old machine code. `core.evaluation.advance2.advance_robot` compiles in the sensing of
`core.sim.sensors2` and the polynomial of `core.um.utility`, so an edit or an upgrade of
either alone would leave workers evaluating with the old kernel: the determinism contract
broken without a sign. Keyed by a digest of every source file of core, a changed kernel
finds an empty folder and compiles afresh; unchanged code finds its cache.

`use_versioned_cache` runs when `core` is imported, before any of its modules compiles.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parent
#: Where the folders go unless NUMBA_CACHE_DIR names a place (the Docker image does).
DEFAULT_BASE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "umevo"
PREFIX = "umevo-core-"


def source_digest(root: str | os.PathLike[str] = CORE) -> str:
    """SHA-256 of the relative path and bytes of every .py file under root, in path order."""
    root = Path(root)
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def versioned_folder(base: str | os.PathLike[str], digest: str) -> str:
    """The cache folder for core at `digest` under base (base itself if it already is one)."""
    base = os.fspath(base)
    if os.path.basename(os.path.normpath(base)).startswith(PREFIX):
        return base
    return os.path.join(base, PREFIX + digest[:16])


def use_versioned_cache() -> str:
    """Point NUMBA_CACHE_DIR at this version's folder, under the one it named (or
    DEFAULT_BASE), and return it. Child processes inherit it and keep it as it is."""
    folder = versioned_folder(
        os.environ.get("NUMBA_CACHE_DIR") or DEFAULT_BASE / "numba", source_digest()
    )
    os.environ["NUMBA_CACHE_DIR"] = folder
    if "numba" in sys.modules:
        # Imported before core: numba read its settings then and rereads them only when it
        # compiles; the dispatchers core is about to create must see the folder already.
        from numba.core import config

        config.reload_config()
    return folder
