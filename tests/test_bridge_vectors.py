"""The Python codec against the shared vectors (the C tests check the same bytes) and the C header."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from firmware_bridge import codec, gen_vectors

ROOT = Path(__file__).resolve().parents[1]
VECTORS = json.loads((ROOT / "firmware_bridge" / "vectors" / "vectors.json").read_text())
FRAMES = {v["name"]: v for v in VECTORS["frames"]}


def test_crc_check_value():
    assert codec.crc32(b"123456789") == 0xCBF43926 == int(VECTORS["crc32"]["check"], 16)


@pytest.mark.parametrize("case", VECTORS["cobs"], ids=lambda c: c["name"])
def test_cobs_vectors(case):
    data, enc = bytes.fromhex(case["input_hex"]), bytes.fromhex(case["encoded_hex"])
    assert codec.cobs_encode(data) == enc
    assert codec.cobs_decode(enc) == data
    assert b"\x00" not in enc and len(enc) <= len(data) + 1 + len(data) // 254


def test_cobs_edge_cases_match_devices_md_table():
    assert codec.cobs_encode(bytes(range(1, 255))) == b"\xff" + bytes(range(1, 255))
    assert len(codec.cobs_encode(bytes(range(1, 256)))) == 257
    with pytest.raises(codec.FrameError):
        codec.cobs_decode(bytes.fromhex("051122"))  # code runs past the end


@pytest.mark.parametrize("name, text, message, seq, t_us", gen_vectors.vector_messages(),
                         ids=lambda x: x if isinstance(x, str) and "_" in x else "")
def test_frame_vectors_byte_for_byte(name, text, message, seq, t_us):
    vec = FRAMES[name]
    wire = bytes.fromhex(vec["frame_hex"])
    assert codec.encode_message(message, seq, t_us) == wire
    frame = codec.decode_frame(wire[:-1])
    assert (frame.msg_type, frame.seq, frame.device_time_us) == (vec["msg_type"], seq, t_us)
    assert frame.message == message
    assert gen_vectors._fields(message) == vec["fields"]  # the JSON documents the exact fields


def test_cobs_254_vector_has_a_full_block():
    wire = bytes.fromhex(FRAMES["imu_batch_cobs_254"]["frame_hex"])
    assert wire[0] == 0xFF and wire[-1] == 0


def test_vectors_file_is_what_the_generator_writes():
    assert gen_vectors.build() == VECTORS


def _c_constants() -> dict[str, int]:
    text = (ROOT / "firmware_bridge" / "c" / "src" / "bridge_protocol.h").read_text()
    out = {m[1]: int(m[2], 0) for m in re.finditer(r"#define (BRIDGE_\w+) (\d+)", text)}
    out.update({m[1]: int(m[2], 0) for m in re.finditer(r"(Bridge\w+) = (0x[0-9A-Fa-f]+|\d+)", text)})
    return out


def test_c_header_agrees_with_codec():
    c = _c_constants()
    assert c["BRIDGE_PROTOCOL_VERSION"] == codec.PROTOCOL_VERSION
    assert c["BRIDGE_HEADER_BYTES"] == codec.HEADER_BYTES
    assert c["BRIDGE_CRC_BYTES"] == codec.CRC_BYTES
    assert c["BRIDGE_MAX_FRAME_BYTES"] == codec.MAX_FRAME_BYTES
    assert c["BRIDGE_MAX_PAYLOAD_BYTES"] == codec.MAX_PAYLOAD_BYTES
    assert c["BRIDGE_MAX_ENCODED_BYTES"] == codec.MAX_ENCODED_BYTES
    assert c["BRIDGE_MAX_BATCH"] == codec.MAX_BATCH
    assert c["BRIDGE_HELLO_PAYLOAD_BYTES"] == codec.Hello.LAYOUT.size
    assert c["BRIDGE_STATUS_PAYLOAD_BYTES"] == codec.Status.LAYOUT.size
    assert c["BRIDGE_REPLY_PAYLOAD_BYTES"] == codec.Reply.LAYOUT.size
    names = {"Hello": "HELLO", "ImuBatch": "IMU_BATCH", "Status": "STATUS", "Reply": "REPLY",
             "RequestHello": "REQUEST_HELLO", "Start": "START", "Stop": "STOP", "SetOdr": "SET_ODR",
             "SetRanges": "SET_RANGES"}
    for c_name, py_name in names.items():
        assert c["BridgeMsg" + c_name] == codec.MsgType[py_name]
    for c_name, py_name in {"Boot": "BOOT", "Streaming": "STREAMING", "HasMag": "HAS_MAG",
                            "HasTemp": "HAS_TEMP"}.items():
        assert c["BridgeHello" + c_name] == codec.HelloFlags[py_name]
    for c_name, py_name in {"Ok": "OK", "BadLength": "BAD_LENGTH", "BadValue": "BAD_VALUE",
                            "UnknownCommand": "UNKNOWN_COMMAND", "SensorError": "SENSOR_ERROR"}.items():
        assert c["BridgeReply" + c_name] == codec.ReplyResult[py_name]
