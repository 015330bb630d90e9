"""Results cached on disk, keyed by a hash of their inputs and of the code that made them.

``cached(name, inputs, compute)`` returns ``compute()`` the first time and the stored
value afterwards, as long as ``inputs`` (any JSON-serialisable description: parameters,
config, profile, seed) and the bcfrepl source code are unchanged. A change to either
recomputes. Values are pickled under ``paths.CACHE``; ``BCFREPL_NO_CACHE=1`` disables
reading (everything recomputes, results are still written).
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import tempfile
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

from . import paths

#: the report package (bcfrepl/report/): it reads results and computes none
_NOT_RESULTS = ("report/",)


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of every .py and .c file of the bcfrepl package but the report's layout
    (bcfrepl/report/ reads results and computes none, so editing it keeps the cache)."""
    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parent
    for f in sorted(list(pkg.rglob("*.py")) + list(pkg.rglob("*.c"))):
        if f.relative_to(pkg).as_posix().startswith(_NOT_RESULTS):
            continue
        h.update(str(f.relative_to(pkg)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def key(name: str, inputs: Any) -> str:
    blob = json.dumps({"name": name, "inputs": inputs, "code": code_version()}, sort_keys=True, default=str)
    return f"{name}-{hashlib.sha256(blob.encode()).hexdigest()[:16]}"


def cached(name: str, inputs: Any, compute: Callable[[], Any], *, verbose: bool = True) -> Any:
    """The value of ``compute()`` for these inputs, from the cache when present."""
    paths.ensure(paths.CACHE)
    path = paths.CACHE / f"{key(name, inputs)}.pkl"
    if path.exists() and os.environ.get("BCFREPL_NO_CACHE") != "1":
        try:
            with open(path, "rb") as f:
                value = pickle.load(f)
            if verbose:
                print(f"[cache] {name}: reused {path.name}")
            return value
        except Exception:  # a truncated or stale file: recompute
            pass
    value = compute()
    fd, tmp = tempfile.mkstemp(dir=paths.CACHE, suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        pickle.dump(value, f)
    os.replace(tmp, path)
    if verbose:
        print(f"[cache] {name}: computed and stored {path.name}")
    return value
