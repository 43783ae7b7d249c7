"""The listener protocol: what the pipeline (``app.pipeline.Pipeline``) and the replay player
(``app.replay_view.ReplayPlayer``) hand their data to.

A ``Listener`` gets the raw decoded samples, each calibrator epoch, the raw device frames, user
annotations and errors; the recorder, the view and the estimates CSV writer are listeners. Callbacks
run on the pipeline's threads and must return quickly; a listener that does real work (disk,
network) is wrapped in a ``ThreadedListener`` (its own thread behind an unbounded, monitored queue).
``ListenerHub`` is the fan-out a pipeline and a replay player share.
"""

from __future__ import annotations

import queue
import threading
from typing import Any

from drivers.sample import ImuSample
from estimator.types import CalibrationState

__all__ = ["Listener", "ThreadedListener", "ListenerHub"]


class Listener:
    """Base class of pipeline listeners (python-can ``Listener`` style). Override what you need."""

    def on_samples(self, samples: list[ImuSample]) -> None:
        """Raw decoded samples, on the source thread, in arrival order. Return quickly."""

    def on_state(self, state: CalibrationState) -> None:
        """One calibrator epoch, on the calibrator thread. Return quickly."""

    def on_raw(self, kind: str, frames: list[tuple[int, bytes]]) -> None:
        """Raw device frames as read off the transport (``drivers.raw.RawTap``): ``kind`` names the
        framing, each frame is (host receive time ns, bytes). On the source thread. Return quickly."""

    def on_annotation(self, kind: str, payload: dict[str, Any]) -> None:
        """A user annotation (e.g. ``"reference"``: a marked static period), from a control thread."""

    def on_error(self, exc: BaseException) -> None:
        """The source or the calibrator failed; the pipeline is stopping."""

    def stop(self) -> None:
        """The pipeline has stopped: flush and release resources."""


class ThreadedListener(Listener):
    """Runs ``inner``'s callbacks on its own thread behind an unbounded queue (never drops).

    ``backlog`` is the number of queued items (monitored: shown in the status, high-water mark kept
    in ``max_backlog``). ``stop()`` drains the queue, then calls ``inner.stop()``.
    """

    def __init__(self, inner: Listener, name: str = "listener") -> None:
        self.inner = inner
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self.max_backlog = 0
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"gyrocal-{name}", daemon=True)
        self._thread.start()

    @property
    def backlog(self) -> int:
        return self._q.qsize()

    def _put(self, item) -> None:
        self._q.put(item)
        n = self._q.qsize()
        if n > self.max_backlog:
            self.max_backlog = n

    def on_samples(self, samples):
        self._put(("s", samples))

    def on_state(self, state):
        self._put(("e", state))

    def on_raw(self, kind, frames):
        self._put(("r", (kind, frames)))

    def on_annotation(self, kind, payload):
        self._put(("a", (kind, payload)))

    def on_error(self, exc):
        self._put(("x", exc))

    def stop(self) -> None:
        self._put(None)
        self._thread.join()
        self.inner.stop()
        if self.error is not None:
            raise self.error

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            if self.error is not None:
                continue  # keep draining; the error is reported at stop()
            kind, payload = item
            try:
                if kind == "s":
                    self.inner.on_samples(payload)
                elif kind == "e":
                    self.inner.on_state(payload)
                elif kind == "r":
                    self.inner.on_raw(*payload)
                elif kind == "a":
                    self.inner.on_annotation(*payload)
                else:
                    self.inner.on_error(payload)
            except BaseException as exc:  # noqa: BLE001 - reported to the owner at stop()
                self.error = exc


class ListenerHub:
    """What a pipeline and a replay player share: their listeners, user annotations to them, and
    handing calibrator epochs out (counted in ``stats.epochs``; the newest kept in ``last_state``).
    Subclasses set ``listeners``, ``stats`` and ``last_state``."""

    listeners: list[Listener]

    def add_listener(self, listener: Listener) -> None:
        self.listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        self.listeners = [x for x in self.listeners if x is not listener]

    def annotate(self, kind: str, payload: dict[str, Any]) -> None:
        """Hand a user annotation to every listener (the recorder writes it to ``/annotations``)."""
        for lis in list(self.listeners):
            lis.on_annotation(kind, payload)

    def _emit(self, states: list[CalibrationState]) -> None:
        for s in states:
            self.stats.epochs += 1
            self.last_state = s
            for lis in self.listeners:
                lis.on_state(s)
