"""Every command README.md and docs/*.md show is one the suite has: each `bcfrepl ...`
subcommand exists and accepts every option shown, each `make` target is in the Makefile,
each `python -m` module and each `python -c "from M import N"` name imports, each path in
backquotes that looks like a repository file exists, and every relative link resolves."""

import contextlib
import importlib
import importlib.util
import io
import re

import pytest

from bcfrepl import cli, paths

PAGES = [paths.ROOT / "README.md", *sorted((paths.ROOT / "docs").glob("*.md"))]
TEXT = {p.relative_to(paths.ROOT).as_posix(): p.read_text() for p in PAGES}
# pages written by other parts of the project; links to them must resolve once they are merged
ELSEWHERE = {"docs/video.md", "docs/model_selection.md", "hardware/README.md"}
GENERATED = ("data/cache/",)  #: written by the first run (untracked): a fresh clone has none yet


def _snippets(prefix: str) -> list[tuple[str, str]]:
    out = []
    for page, text in TEXT.items():
        for m in re.finditer(r"`([^`\n]+)`", text):
            if m.group(1).startswith(prefix):
                out.append((page, m.group(1)))
        for block in re.findall(r"```bash\n(.*?)```", text, re.S):
            for line in block.splitlines():
                line = line.split("#")[0].strip()
                for part in line.split("&&"):
                    if part.strip().startswith(prefix):
                        out.append((page, part.strip()))
    return out


def _help(words: list[str]) -> str:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit) as e:
        cli.main([*words, "--help"])
    assert e.value.code == 0, words
    return buf.getvalue()


def test_bcfrepl_commands_exist_with_their_options():
    seen = {}
    for page, cmd in _snippets("bcfrepl "):
        words = cmd.replace("\\|", "|").split()[1:]
        sub = [words[0]]
        if words[0] in ("rig", "log", "video") and len(words) > 1:
            sub.append(words[1])
        key = tuple(sub)
        if key not in seen:
            seen[key] = _help(sub)
        for opt in re.findall(r"(?<![\w-])(--[a-z][\w-]*)", cmd):
            assert opt in seen[key], f"{page}: `{cmd}`: {' '.join(sub)} has no {opt}"
    assert len(seen) >= 12


def test_make_targets_exist():
    makefile = (paths.ROOT / "Makefile").read_text()
    targets = set(re.findall(r"^([\w-]+):", makefile, re.M))
    for page, cmd in _snippets("make "):
        t = cmd.split()[1]
        assert t in targets, f"{page}: `{cmd}`"


def test_python_modules_and_names_import():
    for page, cmd in _snippets("python -m "):
        mod = cmd.split()[2]
        assert importlib.util.find_spec(mod) is not None, f"{page}: `{cmd}`"
    for page, cmd in _snippets('python -c "from '):
        mod, name = re.match(r'python -c "from ([\w.]+) import (\w+)', cmd).groups()
        assert hasattr(importlib.import_module(mod), name), f"{page}: `{cmd}`"


def test_paths_and_links_resolve():
    for page, text in TEXT.items():
        base = (paths.ROOT / page).parent
        for target in re.findall(r"\]\(([^)#\s]+)", text):
            if target.startswith("http"):
                continue
            rel = (base / target).resolve().relative_to(paths.ROOT).as_posix()
            assert rel in ELSEWHERE or (paths.ROOT / rel).exists(), f"{page}: link {target}"
        for m in re.findall(r"`((?:bcfrepl|tests|scripts|data|notebooks|hardware|docs)/[\w./-]+)`", text):
            if "*" in m or "NN_" in m:  # patterns, not files
                continue
            p = m.split("::")[0]
            if p.startswith(GENERATED):
                assert (paths.ROOT / ".gitignore").read_text().find(p.rstrip("/")) >= 0, f"{page}: `{m}` untracked?"
                continue
            assert p in ELSEWHERE or (paths.ROOT / p).exists() or list(paths.ROOT.glob(p + "*")), f"{page}: `{m}`"
