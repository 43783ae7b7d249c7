"""MCAP recordings: writer (a pipeline listener), crash-tolerant reader, and recovery.

Layout (profile ``gyrocal``; all messages in chunks of at most 32 KiB, zstd, and the chunk in
progress is also closed every ``flush_interval_s`` so that a crash loses well under a second):

| topic | schema (encoding) | message encoding | content |
|---|---|---|---|
| ``/imu`` | ``gyrocal.ImuSample`` (``gyrocal-struct``: the struct format and field names) | ``gyrocal-struct`` | one ``drivers.sample.ImuSample`` per message, ``<11dqqI``: t_s, gyro xyz rad/s, accel xyz m/s^2, mag xyz uT (NaN = none), temp_C (NaN = none), t_host_ns (-1 = none), seq (-1 = none), dropped_before |
| ``/calibration/state`` | ``gyrocal.CalibrationState`` (jsonschema) | ``json`` | one ``estimator.types.CalibrationState`` per epoch, without records |
| ``/calibration/updates`` | ``gyrocal.UpdateRecords`` (jsonschema) | ``json`` | ``{"t_s", "records": [UpdateRecord...]}`` per epoch |
| ``/link/stats`` | ``gyrocal.LinkStats`` (jsonschema) | ``json`` | ``drivers.source.LinkStats`` once per second |
| ``/device/raw`` | none | ``application/octet-stream`` | one raw device frame per message, as read off the transport (``drivers.raw``); channel metadata ``kind`` (``serial-bytes``, ``hid-report``, ``i2c-read``), ``driver``; ``log_time`` = host receive time |
| ``/annotations`` | ``gyrocal.Annotation`` (jsonschema) | ``json`` | ``{"kind", ...}``: user marks, e.g. ``{"kind": "reference", "t0_s", "t1_s", "bias_rad_s", "std_rad_s", "n"}`` (a static reference period marked in the view; ``gyrocal validate`` uses the last one) |

Metadata records (written first, so that a cut file keeps them): ``device`` (DeviceInfo fields),
``gyrocal`` (version, injected bias deg/s, context, notes, sim description).
``log_time`` is the host wall clock (ns) when recorded; ``publish_time`` is the device time t_s in ns.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import re
import struct
import time
from pathlib import Path
from typing import Any

import numpy as np

from drivers.errors import InputFormatError, RecordingError
from drivers.sample import ImuSample

from .io.recording import Recording
from .listener import Listener
from .version import gyrocal_version

__all__ = [
    "McapRecorder", "read_recording_mcap", "read_raw_frames", "recover_mcap", "write_recording_mcap",
    "default_recording_path", "SAMPLE_STRUCT", "CHUNK_SIZE",
]

CHUNK_SIZE = 32 * 1024
SAMPLE_STRUCT = struct.Struct("<11dqqI")
SAMPLE_FIELDS = ("t_s gx gy gz ax ay az mx my mz temp_C t_host_ns seq dropped_before").split()
SAMPLE_DTYPE = np.dtype([("v", "<f8", (11,)), ("t_host_ns", "<i8"), ("seq", "<i8"), ("dropped", "<u4")])
assert SAMPLE_DTYPE.itemsize == SAMPLE_STRUCT.size
ENC_STRUCT = "gyrocal-struct"
TOPIC_IMU = "/imu"
TOPIC_STATE = "/calibration/state"
TOPIC_UPDATES = "/calibration/updates"
TOPIC_LINK = "/link/stats"
TOPIC_RAW = "/device/raw"
TOPIC_ANNOTATIONS = "/annotations"
_NAN3 = (math.nan, math.nan, math.nan)


def default_recording_path(device: str, context: str | None = None, folder: str | Path = "recordings",
                           now: _dt.datetime | None = None) -> Path:
    """``recordings/YYYYmmdd-HHMMSS_<device>[_<context>].mcap`` (names made filesystem-safe)."""
    now = now or _dt.datetime.now()
    def safe(s: str) -> str:
        return re.sub(r"[^A-Za-z0-9.+-]+", "-", s).strip("-") or "device"
    name = f"{now:%Y%m%d-%H%M%S}_{safe(device)}" + (f"_{safe(context)}" if context else "")
    return Path(folder) / f"{name}.mcap"


def _json_schema(title: str) -> bytes:
    return json.dumps({"title": title, "type": "object"}).encode()


def _state_dict(s) -> dict[str, Any]:
    d = {f.name: getattr(s, f.name) for f in dataclasses.fields(s) if f.name != "records"}
    return json.loads(json.dumps(d, default=float, allow_nan=True))


def _str_dict(d: dict[str, Any]) -> dict[str, str]:
    return {str(k): v if isinstance(v, str) else json.dumps(v, default=str) for k, v in d.items()}


class McapRecorder(Listener):
    """Write samples, states, update records and link stats to an MCAP file.

    Use inside a pipeline wrapped in ``ThreadedListener`` (the disk never stalls sampling). A write
    failure (full disk, file gone) does not raise into the pipeline: it is kept in ``error`` (a
    ``RecordingError`` naming the file), recording stops and calibration goes on.
    """

    def __init__(self, path, *, device_info=None, metadata: dict[str, Any] | None = None, source=None,
                 flush_interval_s: float = 0.5, compression: str = "zstd") -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.source = source
        self.error: RecordingError | None = None
        self.samples_written = 0
        self.states_written = 0
        self.flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self._last_link = 0.0
        self._finished = False
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(self.path, "wb")
        except OSError as err:
            raise RecordingError(f"{self.path}: cannot create recording ({err.strerror or err})") from err
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        w = self._w = Writer(self._f, chunk_size=CHUNK_SIZE, compression=comp)
        w.start(profile="gyrocal", library=f"gyrocal {gyrocal_version()}")
        # the device tells what it is when opened: its metadata is written with the first samples
        self._device_info = device_info
        self._device_written = False
        gmeta = {"version": gyrocal_version(), "created": _dt.datetime.now().isoformat(timespec="seconds")}
        gmeta.update(metadata or {})
        w.add_metadata("gyrocal", _str_dict(gmeta))
        sid = w.register_schema("gyrocal.ImuSample", ENC_STRUCT,
                                (SAMPLE_STRUCT.format + " " + " ".join(SAMPLE_FIELDS)).encode())
        self._ch_imu = w.register_channel(TOPIC_IMU, ENC_STRUCT, sid)
        self._ch_state = w.register_channel(
            TOPIC_STATE, "json", w.register_schema("gyrocal.CalibrationState", "jsonschema",
                                                   _json_schema("CalibrationState")))
        self._ch_upd = w.register_channel(
            TOPIC_UPDATES, "json", w.register_schema("gyrocal.UpdateRecords", "jsonschema",
                                                     _json_schema("UpdateRecords")))
        self._ch_link = w.register_channel(
            TOPIC_LINK, "json", w.register_schema("gyrocal.LinkStats", "jsonschema", _json_schema("LinkStats")))
        self._ch_ann = w.register_channel(
            TOPIC_ANNOTATIONS, "json", w.register_schema("gyrocal.Annotation", "jsonschema",
                                                         _json_schema("Annotation")))
        self._ch_raw: dict[str, int] = {}  # kind -> channel, registered with the first frame
        self.raw_frames_written = 0
        self._mono_to_wall_ns = time.time_ns() - time.monotonic_ns()
        self._seq = 0
        self._guard(w.flush)

    # -------------------------------------------------------------- writing
    def _guard(self, fn, *args) -> bool:
        if self.error is not None or self._finished:
            return False
        try:
            fn(*args)
            return True
        except OSError as err:
            self.error = RecordingError(f"{self.path}: recording stopped ({err.strerror or err})")
            return False

    def write_samples(self, samples) -> None:
        self._guard(self._write_samples, samples)

    def _write_samples(self, samples) -> None:
        w, ch, pack = self._w, self._ch_imu, SAMPLE_STRUCT.pack
        if not self._device_written:
            self._device_written = True
            info = self.source.info if self.source is not None else self._device_info
            if info is not None:
                w.add_metadata("device", _str_dict(dataclasses.asdict(info)))
        now = time.time_ns()
        for s in samples:
            m = s.mag_uT if s.mag_uT is not None else _NAN3
            data = pack(s.t_s, *s.gyro_rad_s, *s.accel_m_s2, *m,
                        math.nan if s.temp_C is None else s.temp_C,
                        -1 if s.t_host_ns is None else s.t_host_ns, -1 if s.seq is None else s.seq,
                        s.dropped_before)
            self._seq += 1
            w.add_message(ch, log_time=now, data=data, publish_time=max(0, int(s.t_s * 1e9)), sequence=self._seq)
        self.samples_written += len(samples)
        self._maybe_flush()

    def _maybe_flush(self) -> None:
        t = time.monotonic()
        if self.source is not None and t - self._last_link >= 1.0:
            self._last_link = t
            stats = dataclasses.asdict(self.source.stats)
            self._w.add_message(self._ch_link, log_time=time.time_ns(), data=json.dumps(stats).encode(),
                                publish_time=time.time_ns())
        if t - self._last_flush >= self.flush_interval_s:
            self._last_flush = t
            self._w.flush()

    def on_samples(self, samples: list[ImuSample]) -> None:
        self.write_samples(samples)

    def on_raw(self, kind: str, frames: list[tuple[int, bytes]]) -> None:
        self._guard(self._write_raw, kind, frames)

    def _write_raw(self, kind: str, frames: list[tuple[int, bytes]]) -> None:
        ch = self._ch_raw.get(kind)
        if ch is None:
            info = self.source.info if self.source is not None else self._device_info
            ch = self._ch_raw[kind] = self._w.register_channel(
                TOPIC_RAW, "application/octet-stream", 0,
                {"kind": kind, "driver": getattr(info, "driver", "") or ""})
        off = self._mono_to_wall_ns
        for t_ns, data in frames:
            wall = t_ns + off
            self._w.add_message(ch, log_time=wall, data=data, publish_time=wall)
        self.raw_frames_written += len(frames)
        self._maybe_flush()

    def on_annotation(self, kind: str, payload: dict[str, Any]) -> None:
        self._guard(self._write_annotation, kind, payload)

    def _write_annotation(self, kind: str, payload: dict[str, Any]) -> None:
        body = {"kind": kind, **payload}
        t = payload.get("t1_s", payload.get("t_s", 0.0))
        self._w.add_message(self._ch_ann, log_time=time.time_ns(), data=json.dumps(body).encode(),
                            publish_time=max(0, int(float(t) * 1e9)))
        self._w.flush()  # a mark is rare and precious: out of the chunk in progress at once

    def on_state(self, state) -> None:
        self._guard(self._write_state, state)

    def _write_state(self, state) -> None:
        now = time.time_ns()
        pt = max(0, int(state.t_s * 1e9))
        self._w.add_message(self._ch_state, log_time=now, data=json.dumps(_state_dict(state)).encode(),
                            publish_time=pt)
        if state.records:
            recs = [dataclasses.asdict(r) for r in state.records]
            self._w.add_message(self._ch_upd, log_time=now, publish_time=pt,
                                data=json.dumps({"t_s": state.t_s, "records": recs}).encode())
        self.states_written += 1

    def stop(self) -> None:
        if self._finished:
            return
        if self.error is None:
            self._guard(self._w.finish)
        self._finished = True
        try:
            self._f.close()
        except OSError as err:
            if self.error is None:
                self.error = RecordingError(f"{self.path}: closing failed ({err.strerror or err})")


def write_recording_mcap(path, rec: Recording, metadata: dict[str, Any] | None = None) -> Path:
    """Write a ``Recording`` (e.g. a gyrocal CSV) as a gyrocal MCAP (samples only; lossless float64)."""
    meta = {"source_path": str(rec.path) if rec.path else None, **{k: v for k, v in rec.meta.items()
                                                                   if isinstance(v, (str, int, float, bool))}}
    meta.update(metadata or {})
    r = McapRecorder(path, metadata=meta)
    n = len(rec)
    mag = rec.mag_uT
    temp = rec.temp_C
    batch = []
    for k in range(n):
        m = None if mag is None or np.isnan(mag[k, 0]) else tuple(float(v) for v in mag[k])
        batch.append(ImuSample(float(rec.t_s[k]), tuple(float(v) for v in rec.gyro_rad_s[k]),
                               tuple(float(v) for v in rec.accel_m_s2[k]), m,
                               None if temp is None or np.isnan(temp[k]) else float(temp[k])))
        if len(batch) >= 1000:
            r.write_samples(batch)
            batch = []
    r.write_samples(batch)
    r.stop()
    if r.error is not None:
        raise r.error
    return Path(path)


# ------------------------------------------------------------------ reading
def _iter_records(f, path):
    """Records of an MCAP stream up to the first damage; yields ("end", reason) last."""
    from mcap.exceptions import EndOfFile, InvalidMagic
    from mcap.stream_reader import StreamReader

    reader = StreamReader(f, record_size_limit=1 << 28)
    it = iter(reader.records)
    while True:
        try:
            rec = next(it)
        except StopIteration:
            yield ("end", None)
            return
        except InvalidMagic as err:
            raise InputFormatError(path, f"not an MCAP file ({err})") from err
        except EndOfFile:
            yield ("end", "truncated")
            return
        except Exception as err:  # noqa: BLE001 - damaged tail (bad length, bad zstd frame, ...)
            yield ("end", f"damaged: {type(err).__name__}")
            return
        yield ("rec", rec)


def _open_for_reading(path: Path):
    try:
        return open(path, "rb")
    except OSError as err:
        raise InputFormatError(path, f"cannot open ({err.strerror or err})") from err


def read_recording_mcap(path) -> Recording:
    """Read a gyrocal MCAP into a ``Recording``; works on a file cut by a crash (every whole chunk).

    ``meta``: ``format`` = "gyrocal-mcap", ``device`` / ``gyrocal`` metadata, ``truncated`` (None or
    the reason), ``states`` (number of recorded calibrator epochs), ``non_increasing_dropped``."""
    from mcap.records import Channel, Message, Metadata

    path = Path(path)
    f = _open_for_reading(path)
    imu_ids: set[int] = set()
    state_ids: set[int] = set()
    ann_ids: set[int] = set()
    raw_ids: dict[int, str] = {}
    raw_counts: dict[str, int] = {}
    annotations: list[dict[str, Any]] = []
    chunks: list[bytes] = []
    meta: dict[str, Any] = {"format": "gyrocal-mcap", "truncated": None}
    n_states = 0
    with f:
        for kind, rec in _iter_records(f, path):
            if kind == "end":
                meta["truncated"] = rec
                break
            if isinstance(rec, Message):
                if rec.channel_id in imu_ids:
                    chunks.append(rec.data)
                elif rec.channel_id in state_ids:
                    n_states += 1
                elif rec.channel_id in raw_ids:
                    k = raw_ids[rec.channel_id]
                    raw_counts[k] = raw_counts.get(k, 0) + 1
                elif rec.channel_id in ann_ids:
                    try:
                        annotations.append(json.loads(rec.data))
                    except ValueError:
                        pass  # a damaged mark is not worth losing the recording for
            elif isinstance(rec, Channel):
                if rec.topic == TOPIC_IMU and rec.message_encoding == ENC_STRUCT:
                    imu_ids.add(rec.id)
                elif rec.topic == TOPIC_STATE:
                    state_ids.add(rec.id)
                elif rec.topic == TOPIC_ANNOTATIONS:
                    ann_ids.add(rec.id)
                elif rec.topic == TOPIC_RAW:
                    raw_ids[rec.id] = dict(rec.metadata).get("kind", "")
            elif isinstance(rec, Metadata):
                meta[rec.name] = dict(rec.metadata)
    if not imu_ids:
        raise InputFormatError(path, "no gyrocal /imu channel (not a gyrocal recording, or cut before "
                                     "the first chunk)")
    if not chunks:
        raise InputFormatError(path, "no IMU samples (recording empty or cut before the first whole chunk)")
    bad = [len(c) for c in chunks if len(c) != SAMPLE_STRUCT.size]
    if bad:
        raise InputFormatError(path, f"/imu message of {bad[0]} bytes, expected {SAMPLE_STRUCT.size}")
    arr = np.frombuffer(b"".join(chunks), dtype=SAMPLE_DTYPE)
    v = arr["v"]
    t = v[:, 0]
    prev_max = np.maximum.accumulate(np.concatenate(([-np.inf], t[:-1])))
    keep = t > prev_max
    meta["non_increasing_dropped"] = int((~keep).sum())
    v = v[keep]
    mag = v[:, 7:10].copy()
    temp = v[:, 10].copy()
    meta["states"] = n_states
    meta["raw_frames"] = raw_counts
    meta["annotations"] = annotations
    refs = [a for a in annotations if a.get("kind") == "reference" and "t0_s" in a and "t1_s" in a]
    meta["marked_reference_s"] = (float(refs[-1]["t0_s"]), float(refs[-1]["t1_s"])) if refs else None
    meta["dropped_before"] = int(arr["dropped"][keep].sum())
    dev = meta.get("device", {})
    if dev:
        meta["device_uri"] = dev.get("uri")
    g = meta.get("gyrocal", {})
    if "context" in g:
        try:
            meta["context"] = json.loads(g["context"]) if g["context"].startswith('"') else g["context"]
        except ValueError:
            meta["context"] = g["context"]
    return Recording(
        t_s=v[:, 0].copy(), gyro_rad_s=v[:, 1:4].copy(), accel_m_s2=v[:, 4:7].copy(),
        mag_uT=None if np.isnan(mag).all() else mag,
        temp_C=None if np.isnan(temp).all() else temp,
        meta=meta, path=path,
    )


def read_raw_frames(path) -> list[tuple[str, int, bytes]]:
    """The ``/device/raw`` frames of a gyrocal MCAP (also a cut one): (kind, host wall time ns, bytes)."""
    from mcap.records import Channel, Message

    path = Path(path)
    f = _open_for_reading(path)
    raw_ids: dict[int, str] = {}
    out: list[tuple[str, int, bytes]] = []
    with f:
        for kind, rec in _iter_records(f, path):
            if kind == "end":
                break
            if isinstance(rec, Channel) and rec.topic == TOPIC_RAW:
                raw_ids[rec.id] = dict(rec.metadata).get("kind", "")
            elif isinstance(rec, Message) and rec.channel_id in raw_ids:
                out.append((raw_ids[rec.channel_id], rec.log_time, bytes(rec.data)))
    return out


def recover_mcap(src, dst) -> dict[str, Any]:
    """Rewrite a (possibly truncated) MCAP with summary and index. Returns counts."""
    from mcap.records import Attachment, Channel, Message, Metadata, Schema
    from mcap.writer import CompressionType, Writer

    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise RecordingError(f"{dst}: output must differ from the input")
    fin = _open_for_reading(src)
    try:
        fout = open(dst, "wb")
    except OSError as err:
        fin.close()
        raise RecordingError(f"{dst}: cannot create ({err.strerror or err})") from err
    counts = {"messages": 0, "metadata": 0, "channels": 0, "truncated": None}
    with fin, fout:
        w = Writer(fout, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        w.start(profile="gyrocal", library=f"gyrocal {gyrocal_version()} (recovered)")
        schema_map: dict[int, int] = {0: 0}
        chan_map: dict[int, int] = {}
        for kind, rec in _iter_records(fin, src):
            if kind == "end":
                counts["truncated"] = rec
                break
            if isinstance(rec, Schema):
                if rec.id not in schema_map:
                    schema_map[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel):
                if rec.id not in chan_map:
                    chan_map[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                          schema_map.get(rec.schema_id, 0), dict(rec.metadata))
                    counts["channels"] += 1
            elif isinstance(rec, Message):
                if rec.channel_id in chan_map:
                    w.add_message(chan_map[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                                  rec.sequence)
                    counts["messages"] += 1
            elif isinstance(rec, Metadata):
                w.add_metadata(rec.name, dict(rec.metadata))
                counts["metadata"] += 1
            elif isinstance(rec, Attachment):
                w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
        w.finish()
    return counts
