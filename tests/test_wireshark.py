"""Issue 11 item 5: the Wireshark Lua dissector generated from frame.toml, and serial traffic written
as pcapng with a user link type. tshark (Debian's 4.0) runs the shipped dissector on written
captures; every field it shows must equal the reference codec's decode of that packet's frame."""

import json
import random
import subprocess

import pytest

from conformance.capture.pcapng_export import export_pcapng
from conformance.capture.serial_dump import read_serial_dump, validate_serial_file
from conformance.capture.wireshark import generate, main, shipped_path
from conformance.codec import MotorCmdFrame, RisMode, decode_frame
from conformance.codec.layout import FIELDS
from tests.conftest import require_tool

UAT = 'uat:user_dlts:"User {n} (DLT={dlt})","dex3","0","","0",""'
VALUE_FIELDS = [f.name for f in FIELDS if f.name not in ("head", "mode", "crc32")]


def test_the_shipped_dissector_is_the_generators_output():
    assert shipped_path().read_text(encoding="utf-8") == generate()
    assert main(["--check"]) == 0


def test_the_generator_reads_the_declaration():
    lua = generate()
    for f in FIELDS:  # every frame.toml field, at its declared offset
        assert f'"dex3.{f.name}"' in lua and f"tvb(at + {f.offset}, {f.size})" in lua
    assert "0x04c11db7" in lua and "CRC_INIT, CRC_XOROUT = 0xffffffff, 0x00000000" in lua


def _dump(seed: int = 0) -> tuple[bytes, list[bytes]]:
    rng = random.Random(seed)
    frames = []
    for _ in range(120):
        m = RisMode(rng.choice([*range(7), 15]), rng.choice([0, 1, 1, 1, 6, 3]), rng.randint(0, 1))
        frames.append(MotorCmdFrame(m, rng.randint(-32768, 32767), rng.randint(-32768, 32767),
                                    rng.choice([rng.randint(-(2**31), 2**31 - 1), 0xEEFE]), rng.randint(-32768, 32767),
                                    rng.randint(-32768, 32767), res=rng.choice([0, 0, 0, 7])).encode())
    bad = bytearray(frames[10])
    bad[6] ^= 0x40
    stream = b"\x00\xfe" + b"".join(frames[:10]) + bytes(bad) + b"".join(frames[11:]) + frames[0][:11]
    return stream, frames[:10] + frames[11:]


def _tshark(path, dlt: int = 147) -> list[dict[str, str]]:
    exe = require_tool("tshark", "the dissector test runs tshark on a written capture")
    names = ["frame.number", "frame.comment", "dex3.mode.id", "dex3.mode.status", "dex3.mode.timeout",
             *[f"dex3.{n}" for n in VALUE_FIELDS], "dex3.crc32", "dex3.crc32.ok"]
    cmd = [exe, "-n", "-r", str(path), "-X", f"lua_script:{shipped_path()}", "-o", UAT.format(n=dlt - 147, dlt=dlt),
           "-T", "fields", "-E", "separator=\t", "-E", "occurrence=a", "-E", "aggregator=,"]
    for n in names:
        cmd += ["-e", n]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "Lua" not in proc.stderr or "error" not in proc.stderr.lower(), proc.stderr
    return [dict(zip(names, line.split("\t"))) for line in proc.stdout.splitlines()]


@pytest.mark.parametrize("dlt", [147, 150])
def test_tshark_shows_every_frame_as_the_reference_decodes_it(tmp_path, dlt):
    stream, frames = _dump()
    src, out = tmp_path / "dump.bin", tmp_path / "dump.pcapng"
    src.write_bytes(stream)
    n = export_pcapng(src, out, linktype=dlt)
    rows = _tshark(out, dlt)
    assert len(rows) == n
    frame_rows = [r for r in rows if r["frame.comment"].endswith(": frame")]
    assert len(frame_rows) == len(frames)
    for row, raw in zip(frame_rows, frames):
        ref = decode_frame(raw).to_dict()
        got = {"motor_id": int(row["dex3.mode.id"]), "status": int(row["dex3.mode.status"]),
               "timeout": int(row["dex3.mode.timeout"]), **{k: int(row[f"dex3.{k}"], 0) for k in VALUE_FIELDS}}
        assert got == ref, row
        assert int(row["dex3.crc32"], 16) == int.from_bytes(raw[16:], "little") and row["dex3.crc32.ok"] == "1"
    crc = [r for r in rows if "crc run" in r["frame.comment"]]
    assert len(crc) == 1 and crc[0]["dex3.crc32.ok"] == "0"  # the broken frame: shown, CRC flagged
    assert rows[0]["frame.comment"] == "offset 0: noise run, 2 bytes"


def test_the_exported_file_validates_like_the_raw_dump(tmp_path):
    stream, _ = _dump(1)
    src, out = tmp_path / "dump.bin", tmp_path / "dump.pcapng"
    src.write_bytes(stream)
    export_pcapng(src, out)
    raw, ng = validate_serial_file(src).to_json(), validate_serial_file(out).to_json()
    assert ng["format"] == "pcapng" and ng["linktype"] == 147 and ng["counts"]["packets"] > 100
    for key in ("counts", "motors", "statuses", "order"):
        a, b = dict(raw[key]) if isinstance(raw[key], dict) else raw[key], ng[key]
        if key == "counts":
            b = {k: v for k, v in b.items() if k != "packets"}
        assert a == b, key
    assert [(p["kind"], p["offset"]) for p in raw["problems"]] == [(p["kind"], p["offset"]) for p in ng["problems"]]
    assert all(p["packet"] is not None for p in ng["problems"] if p["offset"] is not None)


def test_a_json_lines_capture_exports_with_its_times(tmp_path):
    frames = [MotorCmdFrame(RisMode(m, 1, 0), 0, 0, k, 0, 0).encode() for k in range(50) for m in range(7)]
    header = {"format": "dex3-conformance-capture", "format_version": 1, "wall_time_ns": 1_800_000_000_000_000_000,
              "t0": 1000, "iut": "serial:pty", "adapter": "serial"}
    lines = [json.dumps(header)]
    for k in range(50):  # one read per round, 1 ms apart (the bridge's 1 kHz)
        lines.append(json.dumps({"t": 1000 + k * 1_000_000, "dir": "rx", "ch": "serial",
                                 "hex": b"".join(frames[7 * k:7 * k + 7]).hex()}))
        lines.append(json.dumps({"t": 1000 + k * 1_000_000 + 10, "dir": "tx", "ch": "serial", "hex": "00"}))
    cap, out = tmp_path / "c.jsonl", tmp_path / "c.pcapng"
    cap.write_text("\n".join(lines) + "\n")
    assert export_pcapng(cap, out) == 350
    dump = read_serial_dump(out)
    assert dump.packet_times_ns[0] == 1_800_000_000_000_000_000 and len(dump.data) == 350 * 20
    rep = validate_serial_file(out)
    assert rep.ok and rep.rates is not None
    assert abs(rep.rates["rounds_per_s"] - 1000) < 1 and abs(rep.motors[3]["rate_hz"] - 1000) < 1
    assert rep.motors[3]["max_interval_s"] == pytest.approx(0.001, abs=1e-6)  # dpkt gives float seconds


def test_export_refuses_what_it_cannot_write(tmp_path):
    from conformance.capture.serial_dump import SerialDumpError

    src = tmp_path / "d.bin"
    src.write_bytes(b"")
    with pytest.raises(SerialDumpError, match="not a user link type"):
        export_pcapng(src, tmp_path / "o.pcapng", linktype=1)
