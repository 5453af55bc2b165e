"""TensorBoard's event files read back without TensorBoard: the TFRecord framing (length, masked
CRC-32C of the length, data, masked CRC-32C of the data), every checksum checked, and the
Event protobufs decoded from the wire format, scalars only (tensorflow/core/util/event.proto,
tensorflow/core/framework/summary.proto)."""

from __future__ import annotations

import struct
from pathlib import Path


def _crc32c_table() -> list[int]:
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
    c = 0xFFFFFFFF
    for byte in data:
        c = _TABLE[(c ^ byte) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def masked(data: bytes) -> int:
    c = crc32c(data)
    return (((c >> 15) | (c << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def records(path: Path) -> list[bytes]:
    data, at, found = path.read_bytes(), 0, []
    while at < len(data):
        header = data[at:at + 8]
        (length,) = struct.unpack("<Q", header)
        (header_crc,) = struct.unpack("<I", data[at + 8:at + 12])
        assert header_crc == masked(header), f"{path}: bad length checksum at byte {at}"
        body = data[at + 12:at + 12 + length]
        (body_crc,) = struct.unpack("<I", data[at + 12 + length:at + 16 + length])
        assert len(body) == length and body_crc == masked(body), f"{path}: bad data checksum at byte {at}"
        found.append(body)
        at += 16 + length
    return found


def _varint(data: bytes, at: int) -> tuple[int, int]:
    value, shift = 0, 0
    while True:
        byte = data[at]
        value |= (byte & 0x7F) << shift
        at += 1
        if not byte & 0x80:
            return value, at
        shift += 7


def fields(message: bytes) -> list[tuple[int, int, object]]:
    """(field number, wire type, value) of a protobuf message: ints, doubles and floats as
    numbers, length-delimited fields as bytes."""
    out, at = [], 0
    while at < len(message):
        key, at = _varint(message, at)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, at = _varint(message, at)
        elif wire == 1:
            (value,), at = struct.unpack("<d", message[at:at + 8]), at + 8
        elif wire == 5:
            (value,), at = struct.unpack("<f", message[at:at + 4]), at + 4
        elif wire == 2:
            length, at = _varint(message, at)
            value, at = message[at:at + length], at + length
        else:
            raise AssertionError(f"wire type {wire} in an event")
        out.append((number, wire, value))
    return out


def events(path: Path) -> list[dict]:
    """Each event: its step, file_version (the first) or scalars {tag: value}."""
    found = []
    for record in records(path):
        event: dict = {"step": 0, "scalars": {}}
        for number, _, value in fields(record):
            if number == 2:
                event["step"] = value
            elif number == 3:
                event["file_version"] = value.decode()
            elif number == 5:  # Summary: repeated Value (1) of tag (1) and simple_value (2)
                for _, _, summary_value in (f for f in fields(value) if f[0] == 1):
                    parts = {n: v for n, _, v in fields(summary_value)}
                    event["scalars"][parts[1].decode()] = parts[2]
        found.append(event)
    return found


def scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    """tag -> [(step, value)] over every event file in `folder`, in order of step."""
    series: dict[str, list[tuple[int, float]]] = {}
    files = sorted(folder.glob("events.out.tfevents.*"))
    assert files, f"no event file in {folder}"
    for path in files:
        found = events(path)
        assert found[0].get("file_version") == "brain.Event:2", path
        for event in found[1:]:
            for tag, value in event["scalars"].items():
                series.setdefault(tag, []).append((event["step"], value))
    return {tag: sorted(points) for tag, points in series.items()}
