"""The frame layout and mode-byte bit fields, read once from ``conformance/data/frame.toml``."""

from __future__ import annotations

import struct
import tomllib
from dataclasses import dataclass
from importlib import resources

_TYPES = {"u8x2": ("2s", None), "u8": ("B", (0, 0xFF)), "i16": ("h", (-(1 << 15), (1 << 15) - 1)),
          "i32": ("i", (-(1 << 31), (1 << 31) - 1)), "u32": ("I", (0, (1 << 32) - 1))}


@dataclass(frozen=True)
class FieldSpec:
    name: str
    type: str
    offset: int
    fmt: str
    range: tuple[int, int] | None

    @property
    def size(self) -> int:
        return struct.calcsize("<" + self.fmt)


@dataclass(frozen=True)
class BitField:
    name: str
    lsb: int
    width: int

    @property
    def max(self) -> int:
        return (1 << self.width) - 1

    @property
    def mask(self) -> int:
        return self.max << self.lsb


def _load() -> dict:
    return tomllib.loads(resources.files("conformance.data").joinpath("frame.toml").read_text("utf-8"))


_DATA = _load()
FRAME_LENGTH: int = _DATA["length"]
HEADER: bytes = bytes.fromhex(_DATA["header"])
CRC_SPAN: tuple[int, int] = tuple(_DATA["crc"]["covers"])  # type: ignore[assignment]
FIELDS: tuple[FieldSpec, ...] = tuple(
    FieldSpec(f["name"], f["type"], f["offset"], *_TYPES[f["type"]]) for f in _DATA["fields"]
)
FIELD_BY_NAME = {f.name: f for f in FIELDS}
# The five raw value fields a scaling profile maps (frame order).
RAW_FIELDS: tuple[str, ...] = ("tor_des", "spd_des", "pos_des", "k_pos", "k_spd")
STRUCT = struct.Struct("<" + "".join(f.fmt for f in sorted(FIELDS, key=lambda f: f.offset)))
assert STRUCT.size == FRAME_LENGTH, "frame.toml fields do not add up to its length"

MODE_BITS: dict[str, BitField] = {
    name: BitField(name, spec["lsb"], spec["width"]) for name, spec in _DATA["mode"].items()
}
BROADCAST_ID: int = _DATA["mode"]["id"]["broadcast"]
STATUS_NAMES: dict[str, int] = dict(_DATA["mode"]["status"]["names"])
STATUS_KNOWN_UNNAMED: tuple[int, ...] = tuple(_DATA["mode"]["status"]["known_unnamed"])


def raw_range(field: str) -> tuple[int, int]:
    r = FIELD_BY_NAME[field].range
    assert r is not None
    return r
