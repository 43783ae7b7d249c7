"""The virtual dev board behind ``emu:bridge``: the C firmware, built for the host, on a pty.

``firmware_bridge/c/host/virtual_board.c`` runs the unmodified firmware core (``bridge_app`` +
``bridge_mpu6050``) against a register-level MPU-6050 model and writes bridge frames into a
pseudo-terminal master; host commands come back through it. This module builds that program on
first use (``make`` into ``firmware_bridge/c/build/``), feeds it a ``drivers.feed.SensorFeed`` over pipes (the board asks for the physical
signals at each chip sample instant; see the C file's header for the pipe records) and paces it in
real time with an injectable clock, or as fast as the host reads.

gyrocal opens ``VirtualBoard.port_path`` with pyserial like any USB port. It is a symlink to the
pty's slave, stable across ``unplug()``/``replug()`` the way a udev symlink is.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import struct
import subprocess
import tempfile
import threading
import tty
from pathlib import Path
from typing import Any

import firmware_bridge

from ..clock import Clock, SystemClock
from ..errors import BackendUnavailableError, DeviceError
from ..feed import SensorFeed
from ..serial.bridge import BridgeSource

__all__ = ["VirtualBoard", "VirtualBoardSource", "open_virtual_board_source", "build_host_firmware"]

C_DIR = Path(firmware_bridge.__file__).resolve().with_name("c")  # the firmware sources, built for the host
BUILD_DIR = C_DIR / "build"
BOARD_EXE = BUILD_DIR / "virtual_board"
_REQUEST = struct.Struct("<QII")  # first sample time (us since boot), period (us), count
_SAMPLE = struct.Struct("<7d")  # accel xyz m/s^2, gyro xyz rad/s, temp C (body frame)
_BUILD_LOCK = threading.Lock()


def build_host_firmware() -> Path:
    """Compile the host port with the system cc (once; ``make`` rebuilds when sources change)."""
    with _BUILD_LOCK:
        BUILD_DIR.mkdir(parents=True, exist_ok=True)
        if shutil.which("make") is None or shutil.which(os.environ.get("CC", "cc")) is None:
            raise BackendUnavailableError("emu:bridge: needs make and a C compiler (cc) to build "
                                          f"{BOARD_EXE}")
        with open(BUILD_DIR / ".lock", "w") as lock:  # other processes building at the same time
            fcntl.flock(lock, fcntl.LOCK_EX)
            proc = subprocess.run(["make", "-s", "-C", str(C_DIR), "virtual_board"],
                                  capture_output=True, text=True)
        if proc.returncode != 0:
            last = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["?"]
            raise BackendUnavailableError(f"emu:bridge: building {BOARD_EXE} failed: {last[0]}")
    return BOARD_EXE


class VirtualBoard:
    """A dev board with an MPU-6050 running the reference firmware, on a pseudo-terminal.

    Parameters
    ----------
    feed : body-frame physical signals (gyro rad/s, specific force m/s^2, temperature C) by time.
    clock : paces the board when ``realtime`` (default ``SystemClock``; a ``VirtualClock`` makes
        real-time pacing instantaneous).
    realtime : True = one sample per ODR period of ``clock`` time, frames dropped when the host
        does not read (like a full USB buffer); False = as fast as the host reads (back-pressure).
    start_time_us : the board's u32 microsecond clock at power-up (e.g. near 2^32 to test wraps).
    drift_ppm : the board clock's rate error (positive = runs fast).
    axis_map : chip mounting, per body axis ``sensor_axis | 0x80 if negated`` (see PROTOCOL.md).
    samples_per_frame : IMU batch size of the firmware.
    """

    def __init__(self, feed: SensorFeed, *, clock: Clock | None = None, realtime: bool = True,
                 start_time_us: int = 0, drift_ppm: float = 0.0,
                 axis_map: tuple[int, int, int] = (0, 1, 2), samples_per_frame: int = 8,
                 autostart: bool = True, git: str = "host") -> None:
        self.feed = feed
        self.clock = clock or SystemClock()
        self.realtime = realtime
        self._args = ["--start-us", str(int(start_time_us) % (1 << 32)), "--drift-ppm", repr(drift_ppm),
                      "--axis", ",".join(str(int(a)) for a in axis_map),
                      "--spf", str(int(samples_per_frame)), "--autostart", "1" if autostart else "0",
                      "--git", git, "--tx-block", "0" if realtime else "1",
                      "--chunk", "1" if realtime else "16"]
        self._dir = Path(tempfile.mkdtemp(prefix="gyrocal-vboard-"))
        self.port_path = str(self._dir / "ttyBRIDGE0")
        self._master: int | None = None
        self._slave: int | None = None
        self._proc: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: BaseException | None = None

    # ----------------------------------------------------------------------------- lifecycle

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def start(self) -> VirtualBoard:
        """Power the board up on a fresh pseudo-terminal."""
        if self.running:
            return self
        exe = build_host_firmware()
        self._dir.mkdir(parents=True, exist_ok=True)
        master, slave = os.openpty()
        tty.setraw(slave)  # before the firmware writes anything (ecosystem.md pitfall 7)
        self._master, self._slave = master, slave
        tmp = self.port_path + ".new"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.port_path)
        self._stop.clear()
        self.error = None
        self._proc = subprocess.Popen([str(exe), "--fd", str(master), *self._args],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      pass_fds=(master,))
        self._thread = threading.Thread(target=self._serve, name="virtual-board", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Power the board off and remove its pseudo-terminal (the port vanishes)."""
        self._stop.set()
        proc, self._proc = self._proc, None
        if proc is not None:
            # kill first: the feed thread may be blocked reading the board's stdout (the board itself
            # blocked on a full pty), and closing that pipe would wait for the reader's lock forever
            proc.kill()  # no state worth a graceful power-off; it may be blocked on a full pty
            proc.wait()
            for pipe in (proc.stdin, proc.stdout):
                try:
                    pipe.close()
                except OSError:
                    pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for name in ("_master", "_slave"):
            fd = getattr(self, name)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, None)

    def unplug(self) -> None:
        """Pull the USB cable: the firmware stops and the pty master closes."""
        self.stop()

    def replug(self) -> None:
        """Plug it back in: the board reboots on a new pty behind the same ``port_path``."""
        self.stop()
        self.start()

    def close(self) -> None:
        self.stop()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> VirtualBoard:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ---------------------------------------------------------------------------- feed server

    def _serve(self) -> None:
        proc = self._proc
        assert proc is not None and proc.stdin is not None and proc.stdout is not None
        out, inp = proc.stdout, proc.stdin
        t_origin = self.clock.now_s()
        feed_at = self.feed.at
        try:
            while not self._stop.is_set():
                req = out.read(_REQUEST.size)
                if len(req) < _REQUEST.size:
                    return  # the board exited
                first_us, period_us, count = _REQUEST.unpack(req)
                if self.realtime:
                    due = t_origin + (first_us + (count - 1) * period_us) * 1e-6
                    self.clock.sleep(due - self.clock.now_s())
                chunks = []
                for k in range(count):
                    v = feed_at((first_us + k * period_us) * 1e-6)
                    chunks.append(_SAMPLE.pack(*v.accel_m_s2, *v.gyro_rad_s, v.temp_C))
                inp.write(b"".join(chunks))
                inp.flush()
        except (BrokenPipeError, ValueError, OSError) as err:  # pipes closed by stop()
            if not self._stop.is_set():
                self.error = err


class VirtualBoardSource(BridgeSource):
    """A ``BridgeSource`` on a virtual board's port; closing it powers the board off."""

    def __init__(self, board: VirtualBoard, baud: int = 921600, **kw: Any) -> None:
        super().__init__(board.port_path, baud, **kw)
        self.board = board
        self.uri = self.info.uri = "emu:bridge"

    def open(self) -> None:
        if not self.board.running:
            self.board.start()
        super().open()

    def close(self) -> None:
        super().close()
        self.board.close()  # power off and remove the port; open() powers it up again


def open_virtual_board_source(name: str, uri: Any = None, *, feed: SensorFeed, clock: Clock | None = None,
                              realtime: bool = True, **kw: Any) -> VirtualBoardSource:
    """Registry entry for ``emu:bridge``: start a virtual board and return a source on its port.

    Options from the URI (``emu:bridge?start_us=4294000000&drift_ppm=20&spf=8``) and keyword
    arguments go to ``VirtualBoard``; ``baud`` goes to the source.
    """
    if feed is None:
        raise DeviceError(f"emu:{name}: needs a sensor feed")
    options = dict(getattr(uri, "options", {}) or {})
    board_kw: dict[str, Any] = {}
    if "start_us" in options:
        board_kw["start_time_us"] = int(options["start_us"])
    if "drift_ppm" in options:
        board_kw["drift_ppm"] = float(options["drift_ppm"])
    if "spf" in options:
        board_kw["samples_per_frame"] = int(options["spf"])
    baud = int(kw.pop("baud", options.get("baud", 921600)))
    board_kw.update(kw)
    board = VirtualBoard(feed, clock=clock, realtime=realtime, **board_kw).start()
    return VirtualBoardSource(board, baud)
