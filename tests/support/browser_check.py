"""Open a report in headless Chromium: no console errors, every plot rendered, a screenshot.

Two Chromium runs (no extra Python packages needed):

1. ``--dump-dom`` after ``--virtual-time-budget``, with ``--enable-logging=stderr --v=0``: the DOM
   after the scripts ran is parsed for plotly graph divs and their rendered ``.main-svg`` (the report
   also writes ``data-plots`` / ``data-plots-rendered`` / ``data-js-errors`` on ``<html>``), and the
   ``CONSOLE`` lines of the log are scanned for ``Uncaught`` errors and ``console.error`` calls
   (the report prefixes those with ``[report-error]``).
2. ``--screenshot`` with ``--window-size``.

Install Chromium on Debian: ``apt-get update && apt-get install -y chromium``.
Usage: ``python -m tests.support.browser_check REPORT.html [--screenshot PNG]`` (exit 0 = ok).
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio")
CONSOLE_RE = re.compile(r":CONSOLE(?:\(\d+\))?:?\d*\]\s*\"(?P<msg>.*)\", source: (?P<src>.*)$")
ERROR_MARKERS = ("Uncaught", "[report-error]", "Unhandled rejection", "Failed to load resource")


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable, or ``None``."""
    env = os.environ.get("CHROMIUM")
    if env and Path(env).exists():
        return env
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        p = shutil.which(name)
        if p:
            return p
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


@dataclass
class BrowserCheck:
    """Result of :func:`check`."""

    report: Path
    plots: int = 0
    rendered: int = 0
    main_svgs: int = 0
    console_errors: list[str] = field(default_factory=list)
    console_messages: list[str] = field(default_factory=list)
    screenshot: Path | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        s = (f"{self.report}: {self.rendered}/{self.plots} plots rendered, "
             f"{len(self.console_errors)} console error(s)")
        if self.screenshot:
            s += f", screenshot {self.screenshot}"
        if self.problems:
            s += "\n  " + "\n  ".join(self.problems)
        return s


def _run(chromium: str, args: list[str], timeout: float) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="cosim-chromium-") as profile:
        cmd = [chromium, *FLAGS, f"--user-data-dir={profile}", *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              env={**os.environ, "HOME": profile})


def check(report: Path | str, screenshot: Path | str | None = None, *, chromium: str | None = None,
          budget_ms: int = 15000, window: str = "1400,3000", timeout: float = 180.0,
          min_plots: int = 1) -> BrowserCheck:
    """Load ``report`` in headless Chromium and check it (see module docstring).

    Parameters
    ----------
    report : path
        The HTML file.
    screenshot : path, optional
        Where to write a PNG screenshot (window ``window``).
    min_plots : int
        The check fails if fewer plotly divs are found.
    """
    report = Path(report).resolve()
    res = BrowserCheck(report)
    chromium = chromium or find_chromium()
    if chromium is None:
        res.problems.append("no chromium found (apt-get install -y chromium)")
        return res
    if not report.is_file():
        res.problems.append(f"report not found: {report}")
        return res
    url = report.as_uri()
    proc = _run(chromium, ["--enable-logging=stderr", "--v=0", f"--virtual-time-budget={budget_ms}",
                           "--dump-dom", url], timeout)
    dom = proc.stdout
    if proc.returncode != 0 or not dom.strip():
        last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
        res.problems.append(f"chromium --dump-dom failed (exit {proc.returncode}) {last}".strip())
    for line in proc.stderr.splitlines():
        m = CONSOLE_RE.search(line)
        if not m:
            continue
        msg = m.group("msg")
        res.console_messages.append(msg)
        if any(k in msg for k in ERROR_MARKERS):
            res.console_errors.append(f"{msg} ({m.group('src')})")
    res.plots = len(re.findall(r'class="[^"]*\bplotly-graph-div\b', dom))
    res.main_svgs = len(re.findall(r'class="[^"]*\bmain-svg\b', dom))
    # a rendered plotly div holds at least one .main-svg; the report's own counter is preferred
    m = re.search(r'data-plots-rendered="(\d+)"', dom)
    res.rendered = int(m.group(1)) if m else min(res.plots, res.main_svgs)
    m = re.search(r'data-js-errors="(\d+)"', dom)
    if m and int(m.group(1)) and not res.console_errors:
        res.console_errors.append(f"{m.group(1)} script error(s) recorded by the page")
    if res.console_errors:
        res.problems.append("console errors: " + "; ".join(res.console_errors[:5]))
    if res.plots < min_plots:
        res.problems.append(f"only {res.plots} plot div(s) found, expected >= {min_plots}")
    if res.rendered < res.plots:
        res.problems.append(f"only {res.rendered} of {res.plots} plots rendered")

    if screenshot is not None:
        shot = Path(screenshot).resolve()
        shot.parent.mkdir(parents=True, exist_ok=True)
        proc = _run(chromium, [f"--virtual-time-budget={budget_ms}", f"--window-size={window}",
                               f"--screenshot={shot}", url], timeout)
        if shot.is_file() and shot.stat().st_size > 0 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n":
            res.screenshot = shot
        else:
            res.problems.append(f"screenshot not written (exit {proc.returncode})")
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path)
    ap.add_argument("--screenshot", type=Path, default=None)
    ap.add_argument("--chromium", default=None)
    ap.add_argument("--budget-ms", type=int, default=15000)
    args = ap.parse_args(argv)
    res = check(args.report, args.screenshot, chromium=args.chromium, budget_ms=args.budget_ms)
    print(("OK " if res.ok else "FAIL ") + res.summary())
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
