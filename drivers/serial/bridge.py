"""Source for dev boards that speak the gyrocal bridge protocol (``serial:PORT?protocol=bridge``).

Transport: a pyserial port (USB CDC, or the virtual dev board's pseudo-terminal). Decode:
``firmware_bridge.codec`` (pure), then the HELLO's LSB-to-SI scales and axis map turn raw sensor
counts into body-frame SI samples. Sample times are the board's own clock (u32 us, extended across
wraps); the host receive time is kept alongside and used only for the latency/drift estimate.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import serial

from drivers.clock import Clock, SystemClock
from drivers.errors import DeviceError
from drivers.raw import RawTap
from drivers.sample import ImuSample
from drivers.source import DeviceInfo, LinkStats
from firmware_bridge import codec
from firmware_bridge.codec import Frame, FrameDecoder, Hello, HelloFlags, ImuBatch, MsgType, Reply, ReplyResult

__all__ = ["BridgeSource", "scale_batch"]


def _axis_picker(axis_map: tuple[int, int, int]):
    """(index, sign) per body axis from a HELLO axis map."""
    return tuple((code & 0x03, -1.0 if code & 0x80 else 1.0) for code in axis_map)


def scale_batch(batch: ImuBatch, hello: Hello, t0_us: int, *, t_host_ns: int | None = None,
                first_seq: int = 0, dropped_before: int = 0) -> list[ImuSample]:
    """Raw counts of one IMU batch to body-frame SI samples (pure).

    Sample k is at device time ``t0_us + k * period_us``; ``dropped_before`` goes on the first one.
    """
    (ia, sa), (ib, sb), (ic, sc) = _axis_picker(hello.axis_map)
    g, a = hello.gyro_scale_rad_s, hello.accel_scale_m_s2
    ga, gb, gc = sa * g, sb * g, sc * g
    aa, ab, ac = sa * a, sb * a, sc * a
    if batch.has_mag:
        (ma, msa), (mb, msb), (mc, msc) = _axis_picker(hello.mag_axis_map)
        m = hello.mag_scale_uT
    temp_index = 9 if batch.has_mag else 6
    ts, to = hello.temp_scale_C, hello.temp_offset_C
    period = batch.period_us
    out = []
    for k, r in enumerate(batch.records):
        mag = (msa * m * r[6 + ma], msb * m * r[6 + mb], msc * m * r[6 + mc]) if batch.has_mag else None
        out.append(ImuSample(
            t_s=(t0_us + k * period) * 1e-6,
            gyro_rad_s=(ga * r[3 + ia], gb * r[3 + ib], gc * r[3 + ic]),
            accel_m_s2=(aa * r[ia], ab * r[ib], ac * r[ic]),
            mag_uT=mag,
            temp_C=r[temp_index] * ts + to if batch.has_temp else None,
            t_host_ns=t_host_ns,
            seq=first_seq + k,
            dropped_before=dropped_before if k == 0 else 0,
        ))
    return out


class BridgeSource:
    """Bridge-protocol board on a serial port.

    ``open()`` opens the port, discards stale input, asks for HELLO and START and waits for the
    HELLO (DeviceError naming the port if none comes: wrong port, baud or protocol). IMU batches that
    arrive before that HELLO are kept and scaled with it (counted lost only if it reports a reboot,
    or beyond ``MAX_EARLY_FRAMES``). ``read`` returns decoded samples; link faults are counted in
    ``stats``; a vanished port raises DeviceError. ``set_odr``/``set_ranges``/``start``/``stop`` send
    commands and wait for the device's REPLY.
    """

    HELLO_TIMEOUT_S = 2.0
    MAX_EARLY_FRAMES = 64  # IMU batches kept while waiting for the first HELLO (~2.5 s at 200 Hz, 8 per frame)
    REPLY_TIMEOUT_S = 1.0

    def __init__(self, port: str, baud: int = 921600, *, serial_factory: Callable[..., Any] = serial.Serial,
                 clock: Clock | None = None) -> None:
        self.port = port
        self.baud = baud
        self._factory = serial_factory
        self._clock = clock or SystemClock()
        self._ser: Any = None
        self._decoder = FrameDecoder()
        self._cmd_seq = 0
        self._pending: list[ImuSample] = []
        self._replies: list[Reply] = []
        self._next_seq = 0
        self._fifo_base: int | None = None
        self._unscaled = 0
        self._early: list[Frame] = []  # IMU batches that came before the first HELLO
        self._timeout_s: float | None = None
        self.hello: Hello | None = None
        self.device_status: codec.Status | None = None
        self._hellos = 0
        self.uri = f"serial:{port}?protocol=bridge"
        self.info = DeviceInfo(uri=self.uri, driver="bridge", chip="unknown")
        self.stats = LinkStats()
        self.raw = RawTap("serial-bytes")

    # ------------------------------------------------------------------------------ Source API

    def open(self) -> None:
        try:
            self._ser = self._factory(self.port, self.baud, timeout=0.05, write_timeout=1.0)
            self._ser.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as err:
            self._ser = None
            raise DeviceError(f"serial:{self.port}: cannot open: {err}") from err
        self._decoder = FrameDecoder()
        self._timeout_s = 0.05
        self._unscaled = 0
        self._early.clear()
        self._pending.clear()
        self._replies.clear()
        self.hello = None
        self._fifo_base = None
        self._send(codec.RequestHello())
        self._send(codec.Start())
        deadline = self._clock.now_s() + self.HELLO_TIMEOUT_S
        while self.hello is None:
            if self._clock.now_s() > deadline:
                self.close()
                raise DeviceError(f"serial:{self.port}: no HELLO from bridge firmware within "
                                  f"{self.HELLO_TIMEOUT_S:g} s (wrong port, baud or protocol?)")
            self._pump(0.05)

    def read(self, timeout_s: float) -> list[ImuSample]:
        if self._ser is None:
            raise DeviceError(f"serial:{self.port}: not open")
        if not self._pending:
            deadline = self._clock.now_s() + max(timeout_s, 0.0)
            while True:
                self._pump(min(0.05, max(deadline - self._clock.now_s(), 0.0)))
                if self._pending or self._clock.now_s() >= deadline:
                    break
        else:
            self._pump(0.0)
        out, self._pending = self._pending, []
        return out

    def close(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass

    # -------------------------------------------------------------------------------- commands

    def start(self) -> Reply:
        return self.command(codec.Start())

    def stop(self) -> Reply:
        return self.command(codec.Stop())

    def set_odr(self, odr_hz: int) -> Reply:
        """Returns the REPLY; ``reply.value`` is the ODR the chip applied (Hz)."""
        return self.command(codec.SetOdr(int(odr_hz)))

    def set_ranges(self, gyro_range_dps: int = 0, accel_range_g: int = 0) -> Reply:
        return self.command(codec.SetRanges(int(gyro_range_dps), int(accel_range_g)))

    def command(self, message: codec.Message) -> Reply:
        """Send a command and wait for its REPLY (samples arriving meanwhile are kept for read).

        Configuration commands also wait for the HELLO the device sends after the REPLY, so that
        ``info`` and ``hello`` describe the new configuration when this returns.
        """
        hellos = self._hellos
        seq = self._send(message)
        deadline = self._clock.now_s() + self.REPLY_TIMEOUT_S
        while True:
            for i, reply in enumerate(self._replies):
                if reply.cmd_seq == seq:
                    del self._replies[i]
                    if reply.result != ReplyResult.OK:
                        raise DeviceError(f"serial:{self.port}: {message.MSG_TYPE.name} refused: "
                                          f"{ReplyResult(reply.result).name}")
                    if message.MSG_TYPE in (MsgType.SET_ODR, MsgType.SET_RANGES, MsgType.REQUEST_HELLO):
                        while self._hellos == hellos:
                            if self._clock.now_s() > deadline:
                                raise DeviceError(f"serial:{self.port}: no HELLO after "
                                                  f"{message.MSG_TYPE.name}")
                            self._pump(0.05)
                    return reply
            if self._clock.now_s() > deadline:
                raise DeviceError(f"serial:{self.port}: no reply to {message.MSG_TYPE.name} "
                                  f"within {self.REPLY_TIMEOUT_S:g} s")
            self._pump(0.05)

    # ------------------------------------------------------------------------------- internals

    def _send(self, message: codec.Message) -> int:
        self._cmd_seq = (self._cmd_seq + 1) & 0xFFFF
        try:
            self._ser.write(codec.encode_message(message, self._cmd_seq))
        except (serial.SerialException, OSError) as err:
            raise DeviceError(f"serial:{self.port}: write failed (unplugged?): {err}") from err
        return self._cmd_seq

    def _pump(self, timeout_s: float) -> None:
        """Read what is available (waiting up to ``timeout_s`` for the first byte) and decode it."""
        ser = self._ser
        if ser is None:
            raise DeviceError(f"serial:{self.port}: not open")
        try:
            if timeout_s != self._timeout_s:  # each change is a tcsetattr: only when needed
                ser.timeout = self._timeout_s = timeout_s
            data = ser.read(max(1, ser.in_waiting))
            if data:
                waiting = ser.in_waiting
                if waiting:
                    data += ser.read(waiting)
        except (serial.SerialException, OSError) as err:
            raise DeviceError(f"serial:{self.port}: device disconnected: {err}") from err
        if data:
            now_ns = time.monotonic_ns()
            self.raw.add(data, now_ns)
            self._handle(self._decoder.feed(data, now_ns))

    def _handle(self, frames: list[Frame]) -> None:
        for frame in frames:
            msg = frame.message
            if frame.msg_type == MsgType.IMU_BATCH:
                if self.hello is not None:
                    self._take_batch(frame)
                elif len(self._early) < self.MAX_EARLY_FRAMES:
                    # a board that streams from power-up sends batches before it answers REQUEST_HELLO
                    # (a stalled host reads them together): keep them until the scale is known
                    self._early.append(frame)
                else:
                    self._unscaled += len(msg.records)
            elif frame.msg_type == MsgType.HELLO:
                self._set_hello(msg)
                early, self._early = self._early, []
                if msg.flags & HelloFlags.BOOT:  # the board restarted: those came from before the reset
                    self._unscaled += sum(len(f.message.records) for f in early)
                else:  # no command came in between: the configuration that HELLO reports made them
                    for f in early:
                        self._take_batch(f)
            elif frame.msg_type == MsgType.STATUS:
                self.device_status = msg
                if self._fifo_base is None:
                    self._fifo_base = msg.fifo_overflows
                self.stats.fifo_overflows = msg.fifo_overflows - self._fifo_base
            elif frame.msg_type == MsgType.REPLY:
                self._replies.append(msg)
                del self._replies[:-16]
        c = self._decoder.counters
        self.stats.frames_ok = c.frames_ok
        self.stats.crc_errors = c.crc_errors
        self.stats.framing_errors = c.framing_errors + c.duplicates
        self.stats.bytes_discarded = c.bytes_discarded
        self.stats.dropped_samples = c.samples_lost + self._unscaled

    def _take_batch(self, frame: Frame) -> None:
        msg = frame.message
        self._next_seq += frame.samples_lost_before
        self._pending.extend(scale_batch(msg, self.hello, frame.time_us, t_host_ns=frame.t_host_ns,
                                         first_seq=self._next_seq, dropped_before=frame.samples_lost_before))
        self._next_seq += len(msg.records)
        self.stats.samples += len(msg.records)

    def _set_hello(self, hello: Hello) -> None:
        self.hello = hello
        self._hellos += 1
        self.info = DeviceInfo(
            uri=self.uri, driver="bridge", chip=hello.chip,
            firmware="{}.{}.{}".format(*hello.fw_version) + (f"+{hello.fw_git}" if hello.fw_git else ""),
            gyro_range_dps=float(hello.gyro_range_dps), accel_range_g=float(hello.accel_range_g),
            odr_hz=float(hello.odr_hz),
            scale_factors={"gyro_rad_s_per_lsb": hello.gyro_scale_rad_s,
                           "accel_m_s2_per_lsb": hello.accel_scale_m_s2,
                           "mag_uT_per_lsb": hello.mag_scale_uT,
                           "temp_C_per_lsb": hello.temp_scale_C, "temp_offset_C": hello.temp_offset_C},
            extra={"who_am_i": hello.who_am_i, "samples_per_frame": hello.samples_per_frame,
                   "axis_map": list(hello.axis_map), "protocol_version": codec.PROTOCOL_VERSION,
                   "port": self.port, "baud": self.baud})

    @property
    def latency_s(self) -> float | None:
        """Current link latency estimate (host receive time above the drift-corrected envelope)."""
        lat = self._decoder.clock.latency_us
        return None if lat is None else lat * 1e-6

    @property
    def drift_ppm(self) -> float | None:
        return self._decoder.clock.drift_ppm
