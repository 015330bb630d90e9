"""Bad input as one line and exit code 2: the error every command line raises, and a JSON reader that raises it."""


class UsageError(Exception):
    """A bad argument or input file: the CLI prints it as one line and exits with code 2."""


def read_json_file(path, label: str) -> dict:
    """The JSON document in ``path``; a missing file or invalid JSON is a UsageError naming
    ``label`` (the option or file the user gave)."""
    import json
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise UsageError(f"{label}: no such file {str(p)!r}")
    try:
        return json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UsageError(f"{label}: {p} is not valid JSON ({e})") from None
