"""Emulated WitMotion WT901 on a pseudo-terminal: the module's byte stream at its UART's pace.

What is modelled (devices.md 14.1):

* A factory unit: the flash holds RSW 0x1E (accel, gyro, angle, mag), RRATE 0x06 = 10 Hz, BAUD
  0x02 = 9600, MAGTYPE 0x72 = 4 (HWT905-TTL datasheet 5.2.9/5.2.10: "0x06:10Hz(default)",
  "0x02:9600(default)"; WT901SDCL datasheet 6 "Baud rate: 4800, 9600 (default), ..."; WT901 manual
  2.4.2 "The default return rate of the module is 10Hz ... The default baud rate is 9600"). The
  registers load from flash at power-up (:meth:`power_cycle`).
* The unlock key: configuration writes are ignored unless ``FF AA 69 88 B5`` came first (newer
  firmware; ``require_unlock=False`` for older units), and the unlock lapses 10 s later ("The serial
  port sending command must be completed within 10S, otherwise it will be automatically locked",
  WIT Standard Communication Protocol).
* ``FF AA 27 addr`` register reads answered by a 0x5F packet with 4 registers (SDK WitReadReg).
* RRATE/RSW/BAUD/MAGTYPE writes take effect at once, as the official SDK expects (wit_c_sdk.c
  WitSetUartBaud: write BAUD, wait 500 ms, then the host re-opens at the new rate;
  WitSetOutputRate: unlock, write RRATE), but live only in RAM: ``FF AA 00 00 00`` (SAVE, value
  SAVE_PARAM 0) copies them to flash, ``FF AA 00 FF 00`` reboots from flash. With
  ``rate_needs_power_cycle=True`` an RRATE write is stored (and read back) but the output rate changes
  only at the next power-up, as the HWT905 datasheet 5.2.9 states ("After the setup is complete, need
  to click save, and re-power the module to take effect").
* Each output cycle is 0x51 accel+temp, 0x52 gyro, 0x53 angle, 0x54 mag (in type order, 11 bytes
  each); a cycle that does not fit the UART's 1 KiB transmit buffer is lost, so a rate the baud rate
  cannot carry drops cycles ("the module will automatically reduce the frequency", WT901 manual
  2.4.2). Bytes leave at ``baud / 10`` bytes per second.
* Baud mismatch, both ways: when the host's termios speed differs from the module's baud rate, the
  bytes are re-sampled as a UART receiver at the other rate would (:func:`uart_resample`: start-bit
  edge, mid-bit samples, a framing error reads as 0x00 as termios does without IGNPAR/PARMRK). The
  host receives garbage and the module does not understand the host's commands.

Pacing: with a :class:`~drivers.clock.SystemClock` the thread follows real time. With a
:class:`~drivers.clock.VirtualClock` it runs in lock-step with the reader: virtual time advances only
when the host has drained the pty (FIONREAD on the slave), so a fast test still sees the module's
timing. ``unplug()`` closes the master (the reader's next read fails like an unplugged adapter).
"""

from __future__ import annotations

import fcntl
import math
import os
import select
import struct
import termios
import threading
import time
import tty

from ..clock import Clock, SystemClock, VirtualClock
from ..feed import SensorFeed
from ..serial.witmotion import BAUD_CODES, KEY_UNLOCK, MAG_UT_PER_LSB, RATE_CODES, packet

__all__ = ["EmulatedWitMotion", "uart_resample", "FACTORY"]

G0_M_S2 = 9.80665
RAD_TO_DEG = 180.0 / math.pi
RATE_HZ = {code: hz for hz, code in RATE_CODES.items()}
BAUD = {code: b for b, code in BAUD_CODES.items()}
TX_BUFFER = 1024
UNLOCK_S = 10.0
REG_SAVE, SAVE_PARAM, SAVE_REBOOT = 0x00, 0x0000, 0x00FF
# What a factory unit's flash holds (see the module docstring).
FACTORY = {0x02: 0x1E, 0x03: RATE_CODES[10], 0x04: BAUD_CODES[9600], 0x72: 4}
_TERMIOS_SPEED = {getattr(termios, f"B{b}"): b for b in BAUD_CODES if hasattr(termios, f"B{b}")}


def _s16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


def uart_resample(data: bytes, tx_baud: int, rx_baud: int) -> bytes:
    """What a UART receiving at ``rx_baud`` reads from ``data`` sent back to back at ``tx_baud``
    (8N1, line idle high before and after).

    The receiver waits for a falling edge, samples the start bit half a bit later (a glitch that is
    high again is ignored), then 8 data bits (LSB first) and the stop bit at its own bit period; a
    low stop bit is a framing error, which a termios port without IGNPAR/PARMRK delivers as 0x00
    (termios(3)). It looks for the next edge from the middle of the stop bit on.
    """
    if tx_baud == rx_baud or not data:
        return bytes(data)
    bits = [1, 1]
    for b in data:
        bits.append(0)
        bits.extend((b >> k) & 1 for k in range(8))
        bits.append(1)
    bits += [1] * 2
    n = len(bits)
    t_tx, t_rx = 1.0 / tx_baud, 1.0 / rx_baud
    edges = [i for i in range(1, n) if bits[i - 1] == 1 and bits[i] == 0]

    def level(t: float) -> int:
        i = int(t / t_tx)
        return bits[i] if i < n else 1

    out = bytearray()
    ready = 0.0
    for i in edges:
        te = i * t_tx
        if te < ready:
            continue
        if level(te + 0.5 * t_rx):  # false start
            ready = te + 0.5 * t_rx
            continue
        v = 0
        for k in range(8):
            v |= level(te + (1.5 + k) * t_rx) << k
        stop = level(te + 9.5 * t_rx)
        out.append(v if stop else 0x00)
        ready = te + 9.5 * t_rx
    return bytes(out)


class EmulatedWitMotion:
    def __init__(self, feed: SensorFeed, clock: Clock | None = None, *, baud: int = 9600,
                 rate_hz: float = 10.0, magtype: int = 4, require_unlock: bool = True,
                 rate_needs_power_cycle: bool = False) -> None:
        """``baud``, ``rate_hz``, ``magtype``: what the flash holds (default: a factory unit)."""
        self.feed = feed
        self.clock = clock or SystemClock()
        self.lockstep = isinstance(self.clock, VirtualClock)
        self.flash = dict(FACTORY)
        self.flash.update({0x03: RATE_CODES[rate_hz], 0x04: BAUD_CODES[baud], 0x72: magtype})
        self.regs = dict(self.flash)
        self._rate_code = self.regs[0x03]  # the output rate in effect
        self.require_unlock = require_unlock
        self.rate_needs_power_cycle = rate_needs_power_cycle
        self._unlocked_until = -math.inf
        self.cycles_sent = 0
        self.cycles_lost = 0
        self.saves = 0
        self.power_cycles = 0
        self.commands: list[tuple[int, int]] = []
        self.garbled_commands = 0
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # before any byte is written (ecosystem.md pitfall 7)
        self.port = os.ttyname(self.slave)
        self._tx = bytearray()
        self._rx = b""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._yaw_deg = 0.0
        self.t_power_s = self.clock.now_s()
        self._next_cycle_t = 0.0
        self._uart_t = 0.0  # device time up to which the UART has been busy

    # -- registers -----------------------------------------------------------------------------------
    @property
    def rate_hz(self) -> float:
        """The output rate in effect (RRATE 0x0C 'single' and 0x0D 'none' send nothing)."""
        return RATE_HZ.get(self._rate_code, 0.0)

    @property
    def baud(self) -> int:
        return BAUD[self.regs[0x04]]

    @property
    def unlocked(self) -> bool:
        return self._device_t() < self._unlocked_until

    def power_cycle(self) -> None:
        """Power off and on: the registers reload from flash, the UART restarts idle, locked."""
        self.regs = dict(self.flash)
        self._rate_code = self.regs[0x03]
        self._unlocked_until = -math.inf
        self._tx.clear()
        self._rx = b""
        self._next_cycle_t = self._device_t()
        self.power_cycles += 1

    def _command(self, reg: int, value: int) -> None:
        self.commands.append((reg, value))
        if reg == 0x69:
            self._unlocked_until = self._device_t() + UNLOCK_S if value == KEY_UNLOCK else -math.inf
            return
        if reg == 0x27:  # register read: 4 consecutive registers in a 0x5F packet
            words = [self.regs.get(value + k, 0) for k in range(4)]
            if not self._tx:
                self._uart_t = max(self._uart_t, self._device_t())
            self._tx += packet(0x5F, [w - 65536 if w > 32767 else w for w in words])
            return
        if self.require_unlock and not self.unlocked:
            return
        if reg == REG_SAVE:
            if value == SAVE_PARAM:
                self.flash = dict(self.regs)
                self.saves += 1
            elif value == SAVE_REBOOT:
                self.power_cycle()
            return
        if reg == 0x03 and value in (*RATE_HZ, 0x0C, 0x0D) or reg == 0x04 and value in BAUD \
                or reg in (0x02, 0x72):
            self.regs[reg] = value
            if reg == 0x03 and not self.rate_needs_power_cycle:
                self._rate_code = value
                self._next_cycle_t = self._device_t()

    # -- the stream ------------------------------------------------------------------------------------
    def _device_t(self) -> float:
        return self.clock.now_s() - self.t_power_s

    def cycle(self, t: float) -> bytes:
        v = self.feed.at(t)
        rsw = self.regs[0x02]
        out = b""
        ax, ay, az = v.accel_m_s2
        if rsw & 0x02:
            out += packet(0x51, [_s16(a / G0_M_S2 / 16.0 * 32768) for a in v.accel_m_s2] + [_s16(v.temp_C * 100)])
        if rsw & 0x04:
            out += packet(0x52, [_s16(g * RAD_TO_DEG / 2000.0 * 32768) for g in v.gyro_rad_s] + [_s16(330)])
        if self.rate_hz:
            self._yaw_deg = (self._yaw_deg + v.gyro_rad_s[2] * RAD_TO_DEG / self.rate_hz + 180) % 360 - 180
        if rsw & 0x08:
            roll = math.degrees(math.atan2(ay, az))
            pitch = math.degrees(math.atan2(-ax, math.hypot(ay, az)))
            out += packet(0x53, [_s16(a / 180.0 * 32768) for a in (roll, pitch, self._yaw_deg)] + [0x2E])
        if rsw & 0x10 and v.mag_uT is not None:
            k = MAG_UT_PER_LSB.get(self.regs[0x72], 1.0)
            out += packet(0x54, [_s16(m / k) for m in v.mag_uT] + [_s16(v.temp_C * 100)])
        return out

    def _host_speed(self) -> int | None:
        try:
            return _TERMIOS_SPEED.get(termios.tcgetattr(self.slave)[4])
        except termios.error:
            return None

    def _pending_at_host(self) -> int:
        buf = fcntl.ioctl(self.slave, termios.FIONREAD, b"\0\0\0\0")
        return struct.unpack("i", buf)[0]

    def _poll_commands(self) -> None:
        while select.select([self.master], [], [], 0)[0]:
            data = os.read(self.master, 256)
            if not data:
                return
            host = self._host_speed()
            if host is not None and host != self.baud:  # the module's UART samples at its own rate
                data = uart_resample(data, host, self.baud)
                self.garbled_commands += 1
            self._rx += data
        rx = self._rx
        while True:
            j = rx.find(b"\xff\xaa")
            if j < 0 or len(rx) - j < 5:
                self._rx = rx[j:] if j >= 0 else rx[-1:]
                return
            reg, lo, hi = rx[j + 2], rx[j + 3], rx[j + 4]
            self._command(reg, lo | hi << 8)
            rx = rx[j + 5:]

    def step(self) -> float:
        """Produce what is due, send what the UART allows; returns the device time of the next event."""
        t = self._device_t()
        self._poll_commands()
        rate = self.rate_hz
        if rate:
            while self._next_cycle_t <= t:
                data = self.cycle(self._next_cycle_t)
                if len(self._tx) + len(data) > TX_BUFFER:
                    self.cycles_lost += 1
                else:
                    if not self._tx:  # an idle UART starts sending when the cycle is queued
                        self._uart_t = max(self._uart_t, self._next_cycle_t)
                    self._tx += data
                    self.cycles_sent += 1
                self._next_cycle_t += 1.0 / rate
        byte_s = 10.0 / self.baud
        n = min(len(self._tx), int((t - self._uart_t) / byte_s + 1e-9))
        if n > 0:
            chunk = bytes(self._tx[:n])
            del self._tx[:n]
            self._uart_t += n * byte_s
            host = self._host_speed()
            if host is not None and host != self.baud:
                chunk = uart_resample(chunk, self.baud, host)
            if chunk:
                os.write(self.master, chunk)
            if self.lockstep and chunk:  # the pty moves bytes to the slave asynchronously: let them land
                t_end = time.monotonic() + 0.002
                while self._pending_at_host() == 0 and time.monotonic() < t_end:
                    time.sleep(0)
        nxt = self._next_cycle_t if rate else t + 0.01
        if self._tx:
            nxt = min(nxt, self._uart_t + min(len(self._tx), 64) * byte_s)
        return nxt

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                nxt = self.step()
                if self.lockstep:
                    deadline = time.monotonic() + 0.5
                    while self._pending_at_host() > 0 and not self._stop.is_set():
                        if time.monotonic() > deadline:
                            break  # reader gone: let time move on (bytes stay queued, like a real pty)
                        time.sleep(0.0002)
                        self._poll_commands()
                    self.clock.sleep(max(nxt - self._device_t(), 1e-5))
                else:
                    self.clock.sleep(min(max(nxt - self._device_t(), 0.0), 0.005))
        except OSError:
            pass  # master closed (unplugged)

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="witmotion-emulator", daemon=True)
            self._thread.start()

    def unplug(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self.master = self.slave = -1

    stop = unplug
