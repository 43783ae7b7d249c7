"""The live view in a real (headless) browser: ``gyrocal demo`` as a subprocess, one Chromium page.

Checks what a user sees: the bias values in the axis rows change, the zero-rate constraint (checkbox
and the hidden ``#bench-state`` marker) is on while the simulated walker stands still at the start
and goes off once it walks, the record button makes a growing file; and at 1280x800 and 1920x1080
the first screen (no scrolling) holds the attitude, the per-axis states, the bias plot, the
constraint strip and the link line, and they update. Screenshots are kept under ``tests/artifacts/``;
``GYROCAL_README_SCREENSHOT=1`` also writes the README's ``docs/screenshot.png`` (1400x900).
Launch flags and the "connected and rendered" conditions: ecosystem.md s. 3.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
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


@contextmanager
def demo_page(tmp_path, *demo_args: str, width=1280, height=800):
    """A fresh ``gyrocal demo`` in ``tmp_path`` and one page on it: yields (page, url); afterwards the
    page is closed, the demo stopped, and it must have exited with status 0."""
    from playwright.sync_api import sync_playwright

    tmp_path.mkdir(parents=True, exist_ok=True)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    proc, url = start_demo(tmp_path, *demo_args)
    try:
        with sync_playwright() as p:
            ctx, page = open_page(p, width, height)
            try:
                yield page, url
            finally:
                ctx.close()
    finally:
        stop_demo(proc)
    assert proc.returncode == 0, proc.stderr.read()[-2000:]


def wait_live(page, url: str) -> None:
    """Connected and rendered: canvas attached, status text shown, the marker ticking, plot visible."""
    from playwright.sync_api import expect

    page.goto(url)
    expect(page.locator("canvas").first).to_be_attached(timeout=30000)
    page.get_by_text(re.compile(r"samples/s")).first.wait_for(timeout=30000)  # the link line
    page.wait_for_function("() => Number(document.querySelector('#bench-state')?.dataset.tick) > 0",
                           timeout=30000)
    expect(page.locator(".uplot").first).to_be_visible(timeout=30000)


def marker(page) -> dict:
    return page.evaluate("() => Object.assign({}, document.querySelector('#bench-state')?.dataset || {})")


NUM_RE = re.compile(r"([+-]\d+\.\d{3}) ± (\d+\.\d{3})")


def shown_bias(page):
    """The bias triple shown in the axis rows (deg/s, as the text reads), or None before the first
    state."""
    rows = page.locator("#calibration .axis-state")
    if rows.count() != 3:
        return None
    out = []
    for k in range(3):
        m = NUM_RE.search(rows.nth(k).inner_text())
        if m is None:
            return None
        out.append(float(m.group(1)))
    return tuple(out)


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


def _with_one_retry(scenario, tmp_path):
    """Run ``scenario`` (it starts its own demo and page); on an assertion failure run it once more,
    fresh; a second failure fails the test."""
    try:
        scenario(tmp_path / "try1")
    except AssertionError as first:
        print(f"first attempt failed ({first!r}); retrying once with a fresh demo")
        scenario(tmp_path / "try2")


def test_demo_in_browser(tmp_path):
    """One page on the live demo. Software WebGL on a 2-core box can starve the page for seconds, so
    the whole scenario gets one fresh retry (new demo, new page); a second failure fails."""
    _with_one_retry(_demo_scenario, tmp_path)


def _demo_scenario(tmp_path):
    # a long standing start: a slow CI page may connect several seconds late
    with demo_page(tmp_path, "--duration", "90", "--still", "25") as (page, url):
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


# page side: where each part of the first screen is, and whether it is really visible there (the
# point at its centre and near its corners hits it: not scrolled away, clipped or covered)
_LAYOUT_JS = """() => {
  const vis = (el) => { if (!el) return null; const r = el.getBoundingClientRect();
    const pts = [[0.5, 0.5], [0.02, 0.05], [0.98, 0.95]];
    const hit = pts.every(([fx, fy]) => { const e = document.elementFromPoint(r.left + fx * r.width, r.top + fy * r.height);
      return !!e && (e === el || el.contains(e)); });
    return {left: r.left, top: r.top, right: r.right, bottom: r.bottom, hit}; };
  const plots = [...document.querySelectorAll('.uplot')];
  const title = (u) => (u.querySelector('.u-title')?.textContent || '');
  const bias = plots.find((u) => /bias|reference/i.test(title(u)));
  const strip = plots.find((u) => u !== bias);
  const rows = [...document.querySelectorAll('#calibration .axis-state')];
  const scene = [...document.querySelectorAll('canvas')].filter((c) => !c.closest('.uplot'))
    .sort((a, b) => b.width * b.height - a.width * a.height)[0];  // the 3-D view (not viser's 0x0 one)
  const centre = document.elementFromPoint(window.innerWidth * 0.4, window.innerHeight * 0.5);
  return {w: window.innerWidth, h: window.innerHeight, bias: vis(bias), biasTitle: bias ? title(bias) : '',
          strip: vis(strip), link: vis(document.querySelector('#link-health')), rows: rows.map(vis),
          states: rows.map((r) => r.dataset.state), t: document.querySelector('#calibration')?.dataset.t,
          sceneAtCentre: !!scene && centre === scene,
          biasPixels: bias ? bias.querySelector('canvas').toDataURL().length + ':' +
                             bias.querySelector('canvas').toDataURL().slice(-64) : ''}; }"""


def dismiss_toasts(page) -> None:
    """Close viser's "Software WebGL rendering detected" notification (it covers the scene)."""
    page.evaluate("""() => { for (const el of document.querySelectorAll('.mantine-Notification-root, [role=alert]'))
                               { const b = el.querySelector('button'); if (b) b.click(); else el.remove(); } }""")


def _scroll_panel_top(page) -> None:
    page.evaluate("""() => { let e = document.querySelector('#calibration');
                              for (; e; e = e.parentElement) if (e.scrollTop) e.scrollTop = 0; }""")


def _first_screen(page):
    """Assert that the first screen shows every part, fully, and return the page's layout."""
    lay = page.evaluate(_LAYOUT_JS)
    size = f"{lay['w']}x{lay['h']}"
    assert lay["sceneAtCentre"], f"{size}: the 3-D attitude view is covered"
    parts = {"bias plot": lay["bias"], "constraint strip": lay["strip"], "link line": lay["link"],
             **{f"axis row {a}": r for a, r in zip("xyz", lay["rows"])}}
    assert len(lay["rows"]) == 3, lay
    for name, r in parts.items():
        assert r is not None, f"{size}: no {name}"
        assert 0 <= r["left"] and r["right"] <= lay["w"] and 0 <= r["top"] and r["bottom"] <= lay["h"], \
            f"{size}: {name} outside the viewport: {r}"
        assert r["hit"], f"{size}: {name} is hidden (scrolled away or covered): {r}"
    assert set(lay["states"]) <= {"learning", "calibrated", "not observable"}, lay["states"]
    return lay


def _updates(page, lay0, timeout_s: float = 15.0) -> dict:
    """Wait until the axis rows (device time, numbers) and the bias plot's pixels have changed."""
    t_end = time.monotonic() + timeout_s
    b0 = shown_bias(page)
    while time.monotonic() < t_end:
        time.sleep(0.5)
        lay = page.evaluate(_LAYOUT_JS)
        if (float(lay["t"]) > float(lay0["t"]) and lay["biasPixels"] != lay0["biasPixels"]
                and shown_bias(page) != b0):
            return lay
    raise AssertionError(f"the first screen did not update in {timeout_s} s: {lay0['t']} -> {lay['t']}")


def test_first_screen_at_two_sizes(tmp_path):
    """1280x800 and 1920x1080: everything to watch on the first screen, updating; then the README
    screenshot at 1400x900 with a reference marked during the standing start. One fresh retry, as
    above."""
    _with_one_retry(_first_screen_scenario, tmp_path)


def _first_screen_scenario(tmp_path):
    with demo_page(tmp_path, "--duration", "150", "--still", "30", width=1280, height=800) as (page, url):
        wait_live(page, url)
        # mark a reference while the walker stands still (the click scrolls the panel)
        page.get_by_role("button", name="Start reference period").click()
        t0 = float(marker(page)["t"] or 0.0)
        page.wait_for_function(f"() => Number(document.querySelector('#bench-state')?.dataset.t) > {t0 + 3.0}",
                               timeout=20000)
        page.get_by_role("button", name="End reference period").click()
        page.wait_for_function("() => document.querySelector('#bench-state')?.dataset.reference",
                               timeout=10000)
        assert float(marker(page)["t"]) < 28.0, "the reference period ran into the walk"
        _scroll_panel_top(page)
        dismiss_toasts(page)
        # the reference switches the plot to the error against it
        page.wait_for_function("() => [...document.querySelectorAll('.uplot .u-title')]"
                               ".some((e) => /^Error vs reference/.test(e.textContent))", timeout=10000)
        for w, h in ((1280, 800), (1920, 1080)):
            page.set_viewport_size({"width": w, "height": h})
            time.sleep(1.0)
            _scroll_panel_top(page)
            lay = _first_screen(page)
            assert lay["biasTitle"].startswith("Error vs reference"), lay["biasTitle"]
            lay = _updates(page, lay)
            _first_screen(page)
            page.screenshot(path=str(ARTIFACTS / f"view_{w}x{h}.png"))
        # the README's screenshot: walking, calibrated, zoomed on the error
        page.set_viewport_size({"width": 1400, "height": 900})
        page.wait_for_function("() => Number(document.querySelector('#bench-state')?.dataset.t) > 50",
                               timeout=90000)
        _scroll_panel_top(page)
        dismiss_toasts(page)
        time.sleep(1.0)
        _first_screen(page)
        page.screenshot(path=str(ARTIFACTS / "view_1400x900.png"))
        if os.environ.get("GYROCAL_README_SCREENSHOT") == "1":
            page.screenshot(path=str(ROOT / "docs" / "screenshot.png"))


def test_first_screen_fits_with_every_reason_shown():
    """The tallest first screen: all three axes not observable (a reason line each) and an error
    line still leave the bias plot and the constraint strip on a 1280x800 screen. An in-process
    view without a device, fed states whose sigma stays flat for 70 s."""
    import numpy as np
    from playwright.sync_api import sync_playwright

    from app.view import BenchView
    from estimator.types import CalibrationState, UpdateRecord

    D = np.radians(1.0)
    view = BenchView(None, port=0)
    try:
        for k in range(700):
            t = 0.1 * k
            rec = UpdateRecord(t, "pseudo_velocity", (0.1,), (0.2,), 0.5, 1, (0.01,), True, "ok")
            view.model.push(CalibrationState(
                t, (0.5 * D, -0.3 * D, 1.2 * D), (0.3 * D, 0.25 * D, 0.4 * D), (0.0,) * 3, (0.005,) * 3, (0.0,) * 3,
                (1.0, 0.0, 0.0, 0.0), (0.0,) * 3, (0.0,) * 3, "walking", ("pseudo_velocity",), (False,) * 3,
                (math.nan,) * 3, False, None, 1.1, (rec,)))
        view.error = ("the device moved during the reference period (gyro std 0.85 deg/s > 0.5): it is not a "
                      "bias reference; mark it again while holding the device still")
        view.render(plot=True, text=True)
        with sync_playwright() as p:
            ctx, page = open_page(p, 1280, 800)
            try:
                page.goto(view.url)
                page.wait_for_function("() => document.querySelectorAll('#calibration .axis-state').length == 3"
                                       " && document.querySelectorAll('.uplot').length >= 2", timeout=30000)
                time.sleep(1.0)
                dismiss_toasts(page)
                lay = _first_screen(page)
                assert lay["states"] == ["not observable"] * 3
                assert page.locator("#calibration .why").count() == 3
                assert page.get_by_text(re.compile(r"^error the device moved")).first.is_visible()
                page.screenshot(path=str(ARTIFACTS / "view_reasons_1280x800.png"))
            finally:
                ctx.close()
    finally:
        view.close()
