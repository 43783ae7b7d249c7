"""Generate ``firmware_bridge/vectors/vectors.json``: the shared byte-exact test vectors.

Both ``tests/test_bridge_vectors.py`` (Python codec) and ``c/tests/test_bridge.c`` (C firmware) build
every frame below from the same fields and compare with these bytes. Regenerating is a deliberate act
(``python -m firmware_bridge.gen_vectors``): a diff in the JSON means the wire format changed.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import asdict
from pathlib import Path

from . import codec
from .codec import Hello, HelloFlags, ImuBatch, MsgType, Reply, ReplyResult, Status, axis_code

__all__ = ["vector_messages", "build", "VECTORS_PATH"]

VECTORS_PATH = Path(__file__).with_name("vectors") / "vectors.json"


def f32(x: float) -> float:
    """The value a float32 field actually carries (so the JSON and C literals are exact)."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def vector_messages() -> list[tuple[str, str, object, int, int]]:
    """(name, description, message, seq, device_time_us) for every frame vector."""
    hello = Hello(
        fw_version=(1, 0, 0), flags=HelloFlags.BOOT | HelloFlags.STREAMING | HelloFlags.HAS_TEMP,
        chip="MPU-6050", fw_git="0123abcd", who_am_i=0x68, samples_per_frame=8,
        gyro_range_dps=2000, accel_range_g=8, mag_range_uT=0, odr_hz=200.0,
        gyro_scale_rad_s=f32(math.radians(1.0 / 16.4)), accel_scale_m_s2=f32(9.80665 / 4096.0),
        mag_scale_uT=0.0, temp_scale_C=f32(1.0 / 340.0), temp_offset_C=f32(36.53),
        axis_map=(axis_code(1, False), axis_code(0, True), axis_code(2, False)),
        mag_axis_map=(0, 1, 2))
    batch = ImuBatch(5000, False, True, ((0, -1, 4096, 16, -16, 0, -3400),
                                         (32767, -32768, 256, 1, 2, 3, 0),
                                         (-256, 255, 4095, -1000, 1000, -2, 1234)))
    edge = ImuBatch(257, False, True, tuple((257, -257, 258, 0x7F7F, -0x7F7F, 511, 0x0102)
                                            for _ in range(18)))
    return [
        ("hello_boot", "HELLO at boot: MPU-6050, +-2000 dps, +-8 g, 200 Hz, chip rotated 90 deg "
         "about z (body x = sensor y, body y = -sensor x)", hello, 0, 0),
        ("imu_batch_temp", "IMU batch, 3 samples with temperature, 5 ms apart", batch, 1,
         1_000_000),
        ("imu_batch_before_wrap", "IMU batch at seq 0xFFFF, device time 2^32 - 4096 us",
         ImuBatch(5000, False, False, ((1, 2, 3, 4, 5, 6),)), 0xFFFF, 0xFFFFF000),
        ("imu_batch_after_wrap", "next batch: seq wrapped to 0, device time wrapped to 904 us",
         ImuBatch(5000, False, False, ((7, 8, 9, 10, 11, 12),)), 0x0000, 904),
        ("imu_batch_cobs_254", "IMU batch whose first 264 bytes are non-zero: a 254-byte COBS "
         "block (code 0xFF) then a continuation", edge, 0x0101, 0x01010101),
        ("status", "STATUS: 12 dropped samples, 1 FIFO overflow, 3456 frames, 2 rx errors",
         Status(12, 1, 3456, 2, 1), 7, 2_000_000),
        ("reply_set_odr", "REPLY to SET_ODR seq 5: OK, 200 Hz applied",
         Reply(MsgType.SET_ODR, ReplyResult.OK, 5, 200.0), 8, 2_005_000),
        ("cmd_request_hello", "host -> device REQUEST_HELLO", codec.RequestHello(), 1, 0),
        ("cmd_start", "host -> device START", codec.Start(), 2, 0),
        ("cmd_stop", "host -> device STOP", codec.Stop(), 3, 0),
        ("cmd_set_odr", "host -> device SET_ODR 100 Hz", codec.SetOdr(100), 4, 0),
        ("cmd_set_ranges", "host -> device SET_RANGES 1000 dps, 4 g", codec.SetRanges(1000, 4), 5,
         0),
    ]


COBS_CASES = [
    ("empty", b""), ("one_zero", b"\x00"), ("two_zeros", b"\x00\x00"),
    ("zero_inside", bytes.fromhex("11220033")), ("no_zero", bytes.fromhex("11223344")),
    ("trailing_zeros", bytes.fromhex("11000000")), ("run_254", bytes(range(1, 255))),
    ("zero_then_254", bytes(range(0, 255))), ("run_255", bytes(range(1, 256))),
    ("run_254_zero", bytes(range(2, 256)) + b"\x00"),
    ("run_253_zero_one", bytes(range(3, 256)) + b"\x00\x01"),
]


def _fields(message) -> dict:
    d = asdict(message)
    for k, v in d.items():
        if isinstance(v, tuple):
            d[k] = [list(x) if isinstance(x, tuple) else x for x in v]
    return d


def build() -> dict:
    return {
        "protocol_version": codec.PROTOCOL_VERSION,
        "crc32": {"parameters": "CRC-32/ISO-HDLC (zlib): width 32, poly 0x04C11DB7, init 0xFFFFFFFF, "
                                "refin true, refout true, xorout 0xFFFFFFFF",
                  "check_input_ascii": "123456789",
                  "check": f"0x{codec.crc32(b'123456789'):08X}"},
        "cobs": [{"name": n, "input_hex": d.hex(), "encoded_hex": codec.cobs_encode(d).hex()}
                 for n, d in COBS_CASES],
        "frames": [{"name": n, "description": text, "msg_type": int(m.MSG_TYPE),
                    "type_name": m.MSG_TYPE.name, "seq": seq, "device_time_us": t,
                    "fields": _fields(m), "frame_hex": codec.encode_message(m, seq, t).hex()}
                   for n, text, m, seq, t in vector_messages()],
    }


def main() -> None:
    VECTORS_PATH.write_text(json.dumps(build(), indent=1) + "\n")
    print(f"wrote {VECTORS_PATH}")


if __name__ == "__main__":
    main()
