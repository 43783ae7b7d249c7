"""The live view in a real (headless) browser: ``gyrocal demo`` as a subprocess, one Chromium page.

Checks what a user sees: the status' bias values change, the zero-rate constraint (checkbox and the
hidden ``#bench-state`` marker) is on while the simulated walker stands still at the start and goes
off once it walks, the record button makes a growing file, and a screenshot is kept under
``tests/artifacts/``. Launch flags and the "connected and rendered" conditions: ecosystem.md s. 3.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "tests" / "artifacts"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not os.path.exists(CHROMIUM), reason=f"{CHROMIUM} not installed (apt-get install chromium)"),
]


def start_demo(tmp_path, *extra: str):
    """``gyrocal demo --port 0 --no-browser`` in ``tmp_path``; returns (process, url)."""
    env = dict(os.environ, GYROCAL_CONFIG_DIR=str(tmp_path / "config"), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "demo", "--port", "0", "--no-browser", *extra],
                            cwd=tmp_path, env=dict(env, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if not line:
        proc.wait(timeout=10)
        raise AssertionError(f"demo exited {proc.returncode}: {proc.stderr.read()[-2000:]}")
    return proc, json.loads(line)["url"]


def stop_demo(proc) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=5)


def open_page(p, width=1280, height=800):
    ctx = p.chromium.launch_persistent_context(tempfile.mkdtemp(prefix="gyrocal-chromium-"),
                                               executable_path=CHROMIUM, headless=True, args=FLAGS,
                                               viewport={"width": width, "height": height})
    return ctx, ctx.pages[0] if ctx.pages else ctx.new_page()


def wait_live(page, url: str) -> None:
    """Connected and rendered: canvas attached, status text shown, the marker ticking, plot visible."""
    from playwright.sync_api import expect

    page.goto(url)
    expect(page.locator("canvas").first).to_be_attached(timeout=30000)
    page.get_by_text(re.compile(r"samples/s")).first.wait_for(timeout=30000)
    page.wait_for_function("() => Number(document.querySelector('#bench-state')?.dataset.tick) > 0",
                           timeout=30000)
    expect(page.locator(".uplot").first).to_be_visible(timeout=30000)


def marker(page) -> dict:
    return page.evaluate("() => Object.assign({}, document.querySelector('#bench-state')?.dataset || {})")


BIAS_RE = re.compile(r"bias\s*\(deg/s\)\s*x\s*([+-]\d+\.\d+).*?y\s*([+-]\d+\.\d+).*?z\s*([+-]\d+\.\d+)", re.S)


def shown_bias(page):
    """The bias triple in the visible status text (deg/s), or None before the first state."""
    text = page.locator("#bench-state").locator("xpath=ancestor::*[contains(., 'samples/s')][1]").inner_text()
    m = BIAS_RE.search(text)
    return None if m is None else tuple(float(v) for v in m.groups())


def zero_rate_consistent(page, want: bool, motions: tuple[str, ...], timeout_s: float) -> bool:
    """Wait until the zero-rate checkbox and the marker both say ``want`` while the marker's motion
    is one of ``motions`` (the server may flip the state between two reads: read again)."""
    box = page.get_by_label("Zero rate (static)")
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        m = marker(page)
        on = "zero_rate" in m.get("active", "").split(",")
        if on == want and m.get("motion") in motions and box.is_checked() == want:
            m2 = marker(page)
            if ("zero_rate" in m2.get("active", "").split(",")) == want and m2.get("motion") in motions:
                return True
        time.sleep(0.1)
    return False


def test_demo_in_browser(tmp_path):
    """One page on the live demo. Software WebGL on a 2-core box can starve the page for seconds, so
    the whole scenario gets one fresh retry (new demo, new page); a second failure fails."""
    try:
        _demo_scenario(tmp_path / "try1")
    except AssertionError as first:
        print(f"first attempt failed ({first!r}); retrying once with a fresh demo")
        _demo_scenario(tmp_path / "try2")


def _demo_scenario(tmp_path):
    from playwright.sync_api import sync_playwright

    tmp_path.mkdir(parents=True, exist_ok=True)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    # a long standing start: a slow CI page may connect several seconds late
    proc, url = start_demo(tmp_path, "--duration", "90", "--still", "25")
    try:
        with sync_playwright() as p:
            ctx, page = open_page(p)
            try:
                wait_live(page, url)
                box = page.get_by_label("Zero rate (static)")
                assert box.is_disabled()  # an indicator, not a control
                # standing start: the zero-rate constraint is applied while still ...
                assert zero_rate_consistent(page, True, ("static", "quasi_static"), 15.0), marker(page)
                b0 = None
                t_end = time.monotonic() + 10
                while b0 is None and time.monotonic() < t_end:
                    b0 = shown_bias(page)
                    time.sleep(0.1)
                assert b0 is not None
                # ... and released once the walker sets off (standing start 10 s + 2-3 s)
                assert zero_rate_consistent(page, False, ("walking", "high_dynamics"), 40.0), marker(page)
                b1 = shown_bias(page)
                assert b1 is not None and b1 != b0, (b0, b1)  # the estimate moves with the data
                # record: the button starts a recording whose file grows
                page.get_by_role("button", name="Start recording").click()
                page.wait_for_function("() => document.querySelector('#bench-state')?.dataset.recording",
                                       timeout=10000)
                rec = Path(marker(page)["recording"])
                rec = rec if rec.is_absolute() else tmp_path / rec
                t_end = time.monotonic() + 10
                while not rec.exists() and time.monotonic() < t_end:
                    time.sleep(0.1)
                size0 = rec.stat().st_size
                t_end = time.monotonic() + 10
                while rec.stat().st_size <= size0 and time.monotonic() < t_end:
                    time.sleep(0.2)
                assert rec.stat().st_size > size0
                assert rec.name.endswith("_emu-bridge_mixed.mcap")
                page.get_by_role("button", name="Stop recording").click()
                page.wait_for_function("() => !document.querySelector('#bench-state')?.dataset.recording",
                                       timeout=10000)
                page.screenshot(path=str(ARTIFACTS / "demo_view.png"))
            finally:
                ctx.close()
    finally:
        stop_demo(proc)
    assert proc.returncode == 0, proc.stderr.read()[-2000:]
