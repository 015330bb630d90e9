"""CURVE key pairs for the laptop <-> robot link (``bcfrepl rig keys``; paper Sec. 4.1's wired link).

Writes, under one directory: ``server.key`` / ``server.key_secret`` (the daemon's pair: the
secret file stays on the Pi), ``client.key`` / ``client.key_secret`` (the laptop's pair),
and ``authorized/client.key`` (the daemon's ZAP allowlist: the public keys it accepts).
Files are zmq.auth certificates (Z85 text); secret files are mode 0600. Existing keys are
kept unless ``force``. :func:`load_key` reads one back (the laptop's link, the e-stop command).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .config import ConfigError


def generate_keys(directory, force: bool = False, quiet: bool = False, client_name: str = "client") -> dict:
    import zmq.auth

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    auth = d / "authorized"
    auth.mkdir(exist_ok=True)
    out = {
        "server_public": d / "server.key",
        "server_secret": d / "server.key_secret",
        "client_public": d / f"{client_name}.key",
        "client_secret": d / f"{client_name}.key_secret",
        "authorized": auth,
    }
    for name in ("server", client_name):
        if force or not (d / f"{name}.key_secret").exists():
            pub, sec = zmq.auth.create_certificates(str(d), name)
            os.chmod(sec, 0o600)
            if not quiet:
                print(f"wrote {pub} and {sec}")
    shutil.copy(out["client_public"], auth / f"{client_name}.key")
    return out


def load_key(path: Path, secret: bool):
    """(public, secret) keys of a zmq.auth certificate file; ``secret``: the file must hold the secret key."""
    import zmq.auth

    try:
        pub, sec = zmq.auth.load_certificate(str(path))
    except (OSError, ValueError) as e:
        raise ConfigError(f"key file {path}: {e}") from None
    if secret and sec is None:
        raise ConfigError(f"key file {path}: holds no secret key")
    return pub, sec
