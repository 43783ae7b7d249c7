"""The bench view's cost: sample-to-screen latency, server-side CPU, memory over time.

    python -m benchmarks.view_bench [--long] [--seconds S] [--screenshot docs/screenshot.png]

1. Latency at 200 Hz input (the virtual dev board ``emu:bridge`` in real time), from the host
   receive time of a sample (``ImuSample.t_host_ns``) to
   - *wire*: a websocket client (Python, the viser protocol) receiving the update that carries a
     state including it: what the server adds (calibrator, render thread, serialisation);
   - *page*: one headless Chromium page's DOM holding that state (a ``MutationObserver`` in the
     page timestamps every new ``#bench-state`` ``data-t``). The page applies scene batches in its
     render loop, so under software WebGL (no GPU here) this is bound by the page's frame rate,
     which is printed too (``requestAnimationFrame`` callbacks per second).
   The newest sample with ``t_s <= data-t`` is the one counted. Same machine, so the page's
   ``performance.timeOrigin + now()`` and Python's ``time.time_ns()`` share the system clock.
2. Server-side CPU of the view at 20 Hz updates: ``time.process_time`` of this process over a run
   with the view (and the page connected) minus the same run without the view; the render
   thread's own CPU from ``/proc/self/task/<tid>/stat`` as well.
3. RSS over time, the virtual board at max speed with the view (page still connected): a row
   every ``rss_every_s`` seconds (``--long``: one hour, a row a minute).
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from .pipeline_bench import rss_mb

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]

# page side: timestamp every new data-t of the marker (the DOM now holds that state)
_OBSERVE_JS = """() => {
  window.__seen = []; let last = null;
  const rec = () => { const el = document.querySelector('#bench-state');
    const t = el && el.dataset.t;
    if (t && t !== last) { last = t; window.__seen.push([Number(t), performance.timeOrigin + performance.now()]); } };
  new MutationObserver(rec).observe(document.body, {subtree: true, childList: true, attributes: true,
                                                    characterData: true});
  rec(); return true; }"""


_RAF_JS = """() => { window.__frames = 0; const f = () => { window.__frames++; requestAnimationFrame(f); };
  requestAnimationFrame(f); return true; }"""


def _wire_probe(port: int, seconds: float) -> list[tuple[float, int]]:
    """(data-t, receive time ns on the monotonic clock) of every marker update a websocket client
    receives in ``seconds`` (viser wire format: two u64 lengths, zstd msgpack, binary buffers)."""
    import asyncio
    import re

    import websockets
    import zstandard

    pat = re.compile(rb'data-t="([0-9.]+)"')
    dctx = zstandard.ZstdDecompressor()
    out: list[tuple[float, int]] = []

    async def run() -> None:
        async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["viser-v1.1.1"],
                                      max_size=None) as ws:
            t_end = time.monotonic() + seconds
            last = None
            while time.monotonic() < t_end:
                try:
                    msg = await asyncio.wait_for(ws.recv(), timeout=max(0.01, t_end - time.monotonic()))
                except asyncio.TimeoutError:
                    break
                now = time.monotonic_ns()
                if not isinstance(msg, bytes) or len(msg) < 16:
                    continue
                n_in, n_c = int.from_bytes(msg[:8], "little"), int.from_bytes(msg[8:16], "little")
                inner = dctx.decompress(msg[16:16 + n_c], max_output_size=n_in)
                found = pat.findall(inner)
                if found and found[-1] != last:
                    last = found[-1]
                    out.append((float(last), now))

    asyncio.run(run())
    return out


def _stamps(capacity: int = 2_000_000):
    from app.listener import Listener

    class _Stamps(Listener):
        """Keeps (t_s, t_host_ns) of every sample (preallocated, no per-sample objects)."""

        def __init__(self) -> None:
            self.t = np.empty(capacity)
            self.host = np.empty(capacity, np.int64)
            self.n = 0

        def on_samples(self, samples) -> None:
            k = self.n
            m = min(len(samples), len(self.t) - k)
            for j in range(m):
                s = samples[j]
                self.t[k + j] = s.t_s
                self.host[k + j] = s.t_host_ns
            self.n = k + m

    return _Stamps()


def _pipeline(realtime: bool, seconds: float, still_s: float = 5.0):
    from app.commands.demo import standing_start_feed
    from app.pipeline import Pipeline
    from drivers.registry import open_source

    feed, _ = standing_start_feed("mixed", seconds + 10.0, 1, still_s)
    return Pipeline(open_source("emu:bridge", feed=feed, realtime=realtime))


def _thread_cpu_s(native_id: int) -> float:
    try:
        with open(f"/proc/self/task/{native_id}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return math.nan


def open_browser(p, width: int = 1280, height: int = 800):
    """One headless Chromium page (ecosystem.md s. 3 launch); returns (context, page)."""
    ctx = p.chromium.launch_persistent_context(tempfile.mkdtemp(prefix="gyrocal-chromium-"),
                                               executable_path=CHROMIUM, headless=True, args=FLAGS,
                                               viewport={"width": width, "height": height})
    return ctx, (ctx.pages[0] if ctx.pages else ctx.new_page())


def wait_live(page, url: str, timeout_ms: int = 30000) -> None:
    page.goto(url)
    page.locator("canvas").first.wait_for(state="attached", timeout=timeout_ms)
    page.wait_for_function("() => Number(document.querySelector('#bench-state')?.dataset.tick) > 0",
                           timeout=timeout_ms)
    page.wait_for_function("() => document.querySelector('#bench-state')?.dataset.t", timeout=timeout_ms)


def dismiss_toasts(page) -> None:
    """Close viser's "Software WebGL rendering detected" notification (it covers the scene)."""
    page.evaluate("""() => { for (const el of document.querySelectorAll('.mantine-Notification-root, [role=alert]'))
                               { const b = el.querySelector('button'); if (b) b.click(); else el.remove(); } }""")


def _cpu_run(seconds: float, with_view: bool, page=None, wire: bool = False) -> dict:
    from app.view import BenchView

    pipe = _pipeline(True, seconds)
    stamps = _stamps()
    pipe.add_listener(stamps)
    view = BenchView(pipe, port=0) if with_view else None
    seen = []
    try:
        pipe.start()
        if page is not None and view is not None:
            wait_live(page, view.url)
            page.evaluate(_OBSERVE_JS)
            page.evaluate(_RAF_JS)
        c0, w0 = time.process_time(), time.monotonic()
        r0 = _thread_cpu_s(view._thread.native_id) if view is not None else 0.0
        tick0 = view.ticks if view is not None else 0
        wire_seen = _wire_probe(view.port, seconds) if (wire and view is not None) else None
        if wire_seen is None:
            time.sleep(seconds)
        cpu, wall = time.process_time() - c0, time.monotonic() - w0
        render_cpu = (_thread_cpu_s(view._thread.native_id) - r0) if view is not None else 0.0
        frames = 0
        if page is not None and view is not None:
            seen = page.evaluate("() => window.__seen")
            frames = page.evaluate("() => window.__frames")
        ticks = view.ticks - tick0 if view is not None else 0
    finally:
        pipe.stop()
        if view is not None:
            view.close()
    out = {"cpu_fraction": cpu / wall, "render_thread_cpu_fraction": render_cpu / wall,
           "samples_per_s": pipe.stats.samples / max(pipe.stats.elapsed_s, 1e-9), "renders": ticks,
           "page_frames_per_s": frames / wall}
    if seen:
        out["latency_ms"] = _latencies(stamps, seen)
    if wire_seen:
        out["wire_latency_ms"] = _wire_latencies(stamps, wire_seen)
    return out


def _wire_latencies(stamps, seen) -> np.ndarray:
    """ms from each sample's host receive time to the websocket receive (monotonic ns) of the first
    state that includes it."""
    t, host = stamps.t[:stamps.n], stamps.host[:stamps.n]
    lat = []
    for t_state, recv_ns in seen[1:]:  # the first one predates the probe
        k = int(np.searchsorted(t, t_state + 1e-9, side="right")) - 1
        if k >= 0:
            lat.append((recv_ns - host[k]) * 1e-6)
    return np.asarray(lat)


def _latencies(stamps, seen) -> np.ndarray:
    """As ``_wire_latencies`` for the page's stamps (epoch ms, same machine's clock)."""
    offset_ns = time.time_ns() - time.monotonic_ns()  # epoch -> monotonic
    return _wire_latencies(stamps, [(t_state, page_ms * 1e6 - offset_ns) for t_state, page_ms in seen])


def _rss_run(seconds: float, every_s: float, page=None) -> list[tuple[float, float, int]]:
    from app.view import BenchView

    pipe = _pipeline(False, 300.0)  # beyond its end the feed holds its last value: fine for memory
    view = BenchView(pipe, port=0)
    rows = []
    try:
        pipe.start()
        if page is not None:
            wait_live(page, view.url)
        t0 = time.monotonic()
        print(f"{'t [s]':>7s} {'RSS [MB]':>9s} {'samples':>10s} {'epochs':>8s}", flush=True)
        nxt = t0
        while True:
            now = time.monotonic() - t0
            rows.append((now, rss_mb(), pipe.stats.samples))
            print(f"{now:7.0f} {rows[-1][1]:9.1f} {pipe.stats.samples:10d} {pipe.stats.epochs:8d}", flush=True)
            if now >= seconds or not pipe.running:
                break
            nxt += every_s
            time.sleep(max(0.0, nxt - time.monotonic()))
    finally:
        # work-around: VirtualBoard.stop() closes the board's stdout while its feed thread is blocked
        # reading it (BufferedReader lock) before killing the process, which can hang at max speed;
        # power the board off first (reported; firmware_bridge is not this module's)
        proc = getattr(getattr(pipe.source, "board", None), "_proc", None)
        if proc is not None:
            proc.kill()
        pipe.stop()
        view.close()
    return rows


def bench_view(seconds: float = 12.0, rss_seconds: float = 30.0, rss_every_s: float = 5.0,
               long: bool = False) -> dict:
    """Print and return the view's latency, CPU and RSS figures (module docstring). ~60 s by default."""
    if long:
        rss_seconds, rss_every_s = 3600.0, 60.0
    have_browser = os.path.exists(CHROMIUM) or shutil.which("chromium") is not None
    res: dict = {}
    print("view benchmark: emu:bridge at 200 Hz, view pushes each state (<= 20 Hz), text and plots at 4 Hz")
    base = _cpu_run(seconds, with_view=False)
    wire = _cpu_run(seconds, with_view=True, wire=True).get("wire_latency_ms", np.zeros(0))
    if have_browser:
        from playwright.sync_api import sync_playwright

        with sync_playwright() as p:
            ctx, page = open_browser(p)
            try:
                with_view = _cpu_run(seconds, with_view=True, page=page)
                print(f"\nRSS at max speed (virtual board unpaced, view + one page), every {rss_every_s:g} s")
                rows = _rss_run(rss_seconds, rss_every_s, page)
            finally:
                ctx.close()
    else:
        print(f"({CHROMIUM} not found: no page; latency not measured)")
        with_view = _cpu_run(seconds, with_view=True)
        print(f"\nRSS at max speed (virtual board unpaced, view, no page), every {rss_every_s:g} s")
        rows = _rss_run(rss_seconds, rss_every_s)
    lat = with_view.pop("latency_ms", np.zeros(0))
    res["cpu_without_view"] = base["cpu_fraction"]
    res["cpu_with_view"] = with_view["cpu_fraction"]
    res["view_cpu_fraction"] = with_view["cpu_fraction"] - base["cpu_fraction"]
    res["render_thread_cpu_fraction"] = with_view["render_thread_cpu_fraction"]
    res["renders_per_s"] = with_view["renders"] / seconds  # the server's pushes
    res["input_samples_per_s"] = with_view["samples_per_s"]
    if wire.size:
        res.update({"wire_latency_ms_median": float(np.median(wire)),
                    "wire_latency_ms_p90": float(np.percentile(wire, 90)),
                    "wire_latency_ms_p99": float(np.percentile(wire, 99)), "wire_updates_per_s": wire.size / seconds})
    res["page_frames_per_s"] = with_view.get("page_frames_per_s", 0.0)
    if lat.size:
        res.update({"latency_ms_median": float(np.median(lat)), "latency_ms_p90": float(np.percentile(lat, 90)),
                    "latency_ms_p99": float(np.percentile(lat, 99)), "latency_ms_max": float(lat.max()),
                    "page_updates_per_s": lat.size / seconds})
    res["rss_mb_start"], res["rss_mb_end"] = rows[0][1], rows[-1][1]
    res["rss_mb_growth_per_min"] = ((rows[-1][1] - rows[min(1, len(rows) - 1)][1])
                                    / max((rows[-1][0] - rows[min(1, len(rows) - 1)][0]) / 60.0, 1e-9))
    res["max_speed_samples_per_s"] = rows[-1][2] / max(rows[-1][0], 1e-9)
    print(f"\ninput {res['input_samples_per_s']:.1f} samples/s, {res['renders_per_s']:.1f} renders/s")
    if wire.size:
        print(f"sample-to-wire latency (websocket client, {wire.size} updates = {res['wire_updates_per_s']:.1f}/s): "
              f"median {res['wire_latency_ms_median']:.1f} ms, p90 {res['wire_latency_ms_p90']:.1f} ms, "
              f"p99 {res['wire_latency_ms_p99']:.1f} ms")
    if lat.size:
        print(f"page frame rate (software WebGL): {res['page_frames_per_s']:.1f} frames/s")
        print(f"sample-to-screen latency (one page, {lat.size} page updates = {res['page_updates_per_s']:.1f}/s): "
              f"median {res['latency_ms_median']:.0f} ms, p90 {res['latency_ms_p90']:.0f} ms, "
              f"p99 {res['latency_ms_p99']:.0f} ms, max {res['latency_ms_max']:.0f} ms")
    print(f"server CPU: {100 * res['cpu_without_view']:.1f} % of a core without the view, "
          f"{100 * res['cpu_with_view']:.1f} % with it -> view {100 * res['view_cpu_fraction']:.1f} % "
          f"(render thread alone {100 * res['render_thread_cpu_fraction']:.1f} %)")
    print(f"RSS {res['rss_mb_start']:.1f} -> {res['rss_mb_end']:.1f} MB "
          f"({res['rss_mb_growth_per_min']:+.2f} MB/min after the first row) at "
          f"{res['max_speed_samples_per_s']:.0f} samples/s")
    return res


def screenshot(path: str | Path, wait_s: float = 50.0, width: int = 1100, height: int = 1950) -> Path:
    """A screenshot of the demo's live view after ``wait_s`` s (for the README), with a reference
    period marked during the standing start."""
    from playwright.sync_api import sync_playwright

    from app.view import BenchView

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    still_s = 20.0
    pipe = _pipeline(True, 120.0, still_s)
    view = BenchView(pipe, port=0, context="mixed")

    def until(t_s: float) -> float:  # wait for device time t_s; returns the state's time
        while view.model.state is None or view.model.state.t_s < t_s:
            time.sleep(0.05)
        return view.model.state.t_s

    try:
        with sync_playwright() as p:
            ctx, page = open_browser(p, width, height)
            try:
                page.goto(view.url)
                page.wait_for_function("() => Number(document.querySelector('#bench-state')?.dataset.tick) > 0",
                                       timeout=60000)
                pipe.start()  # the walk starts by standing still for still_s
                t0 = until(0.0)
                until(t0 + 0.5)
                view.toggle_reference()  # mark a reference there, as a user would
                until(t0 + 4.0)
                view.toggle_reference()
                until(max(t0, 0.0) + wait_s)
                dismiss_toasts(page)
                time.sleep(1.0)
                page.screenshot(path=str(path))
            finally:
                ctx.close()
    finally:
        pipe.stop()
        view.close()
    print(f"screenshot: {path} ({path.stat().st_size / 1024:.0f} kB)")
    return path


if __name__ == "__main__":  # pragma: no cover - benchmark entry point
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--long", action="store_true", help="RSS over one hour")
    ap.add_argument("--seconds", type=float, default=12.0, help="latency/CPU run length (each of two runs)")
    ap.add_argument("--screenshot", metavar="PNG", help="only take the README screenshot")
    a = ap.parse_args()
    if a.screenshot:
        screenshot(a.screenshot)
    else:
        bench_view(a.seconds, long=a.long)
