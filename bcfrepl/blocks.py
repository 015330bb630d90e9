"""Generated blocks in Markdown files: the one reader and writer of ``<!-- BEGIN name -->`` blocks.

Every page the project fills from data (README.md, docs/*.md, hardware/README.md,
bcfrepl/video/README.md) marks each generated part as::

    <!-- BEGIN name -->
    body
    <!-- END name -->

A block's body is what lies between the line of its BEGIN marker and the newline before its
END marker; writing a body puts exactly one newline between it and END. Every writer
(``scripts/update_readme.py``, the model-selection study, the video accuracy runs,
``hardware/laptop/measurements.py``) goes through :func:`fill`, so a page reads the same whoever filled it.
"""

from __future__ import annotations

import re
from pathlib import Path

_ANY = re.compile(r"<!-- BEGIN ([\w-]+) -->\n(.*?)\n?<!-- END \1 -->", re.S)


def _pattern(name: str) -> re.Pattern:
    n = re.escape(name)
    return re.compile(rf"(<!-- BEGIN {n} -->\n)(.*?)\n?(<!-- END {n} -->)", re.S)


def names(text: str) -> list[str]:
    """The names of the blocks in ``text``, in order."""
    return [m.group(1) for m in _ANY.finditer(text)]


def bodies(text: str) -> dict[str, str]:
    """name -> body of every block in ``text``."""
    return {m.group(1): m.group(2) for m in _ANY.finditer(text)}


def read(text: str, name: str) -> str | None:
    """The body of block ``name`` in ``text`` (None when there is no such block)."""
    m = _pattern(name).search(text)
    return m.group(2) if m else None


def fill(text: str, blocks: dict[str, str], *, missing: str = "raise") -> str:
    """``text`` with the body of each block named in ``blocks`` replaced.

    ``missing='raise'``: a name with no block in ``text`` is a KeyError (a page lost its
    markers); ``'skip'``: such names are left out (a writer filling several pages).
    """
    if missing not in ("raise", "skip"):
        raise ValueError(f"missing: 'raise' or 'skip', got {missing!r}")
    for name, body in blocks.items():
        pat = _pattern(name)
        if not pat.search(text):
            if missing == "raise":
                raise KeyError(f"no block {name!r} (no <!-- BEGIN {name} --> ... <!-- END {name} --> pair)")
            continue
        body = body.rstrip("\n")
        text = pat.sub(lambda m, body=body: m.group(1) + body + "\n" + m.group(3), text)
    return text


def fill_file(path, blocks: dict[str, str], *, missing: str = "raise") -> bool:
    """:func:`fill` a file in place; True when its text changed (the file is written only then)."""
    path = Path(path)
    text = path.read_text()
    new = fill(text, blocks, missing=missing)
    if new != text:
        path.write_text(new)
    return new != text


def read_file(path, name: str) -> str | None:
    """The body of block ``name`` in the file ``path`` (None when it has no such block)."""
    return read(Path(path).read_text(), name)
