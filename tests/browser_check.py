"""Open an HTML page in headless Chromium at 1280 px and report what the browser rendered.

``python tests/browser_check.py build/report/index.html`` prints the check's JSON and writes
a screenshot beside the page; tests/test_report_browser.py uses :func:`check` on a report
built from fixture inputs. The page is copied with a small script appended that waits for
the load event and writes, into the DOM, what the browser laid out: the viewport and
document widths, every element wider than the viewport, every image's natural size, the
sections and their heights. ``--dump-dom`` returns that DOM; nothing is parsed as text
that the browser did not lay out.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)

PROBE = "<script>\n" + (Path(__file__).with_name("report_probe.js")).read_text() + "</script>\n"


def find_chromium() -> str | None:
    env = os.environ.get("BCFREPL_CHROMIUM")
    for c in ([env] if env else []) + list(CHROMIUM_CANDIDATES):
        if c and Path(c).exists() and os.access(c, os.X_OK):
            return c
    return shutil.which("chromium")


def _run(chromium: str, args: list[str], profile_dir: Path, timeout_s: float = 90) -> subprocess.CompletedProcess:
    cmd = [chromium, *FLAGS, f"--user-data-dir={profile_dir}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)


def check(page: Path, screenshot: Path | None = None, width: int = 1280, height: int = 1600) -> dict:
    """Render ``page`` at ``width`` px; returns the probe's JSON (plus the wall time) and
    writes ``screenshot`` (the top ``height`` px) when given."""
    chromium = find_chromium()
    if chromium is None:
        raise FileNotFoundError("no chromium found (apt-get install chromium)")
    page = Path(page).resolve()
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="bcfrepl-chromium-") as tmp:
        tmp = Path(tmp)
        probe = page.parent / f".{page.stem}.check.html"
        text = page.read_text()
        probe.write_text(text.replace("</body>", PROBE + "</body>") if "</body>" in text else text + PROBE)
        try:
            r = _run(
                chromium,
                [f"--window-size={width},{height}", "--virtual-time-budget=15000", "--dump-dom", probe.as_uri()],
                tmp / "profile-dom",
            )
        finally:
            probe.unlink(missing_ok=True)
        found = re.findall(r'<pre id="__bcfrepl_check__">(.*?)</pre>', r.stdout, re.S)
        if not found:
            raise RuntimeError(f"chromium returned no probe result (rc {r.returncode}): {r.stderr[-2000:]}")
        out = json.loads(html.unescape(found[-1]))
        if screenshot is not None:
            screenshot = Path(screenshot).resolve()
            s = _run(
                chromium,
                [
                    f"--window-size={width},{height}",
                    f"--screenshot={screenshot}",
                    "--virtual-time-budget=15000",
                    page.as_uri(),
                ],
                tmp / "profile-shot",
            )
            out["screenshot"] = str(screenshot) if screenshot.exists() else f"failed: {s.stderr[-500:]}"
    out["seconds"] = round(time.time() - t0, 2)
    out["chromium"] = chromium
    return out


if __name__ == "__main__":
    p = Path(sys.argv[1] if len(sys.argv) > 1 else "build/report/index.html")
    print(json.dumps(check(p, p.parent / "screenshot_1280.png"), indent=1))
