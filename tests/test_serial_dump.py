"""capture validate --serial (issue 11 items 3 and 6): raw RS485 dumps and DLT_USER pcapng files,
judged frame by frame, with gaps per motor, rates, and which CRC a dump's frames carry."""

import importlib
import json
import random

import numpy as np
import pytest

from conformance.capture.serial_dump import analyse_dump, read_serial_dump, validate_serial_file
from conformance.checks.codec.frame import FRAME_CRC_VARIANTS
from conformance.cli import main
from conformance.codec import MotorCmdFrame, RisMode
from conformance.hand.model import HAND


def rounds(n: int, status: int = 1, seed: int = 0) -> list[bytes]:
    """n rounds of one frame per motor, 0..6, with varying values (as a bridge writes them)."""
    rng = random.Random(seed)
    return [MotorCmdFrame(RisMode(m, status, 0), rng.randint(-900, 900), rng.randint(-900, 900),
                          rng.randint(-90000, 90000), rng.randint(0, 3000), rng.randint(0, 3000)).encode()
            for _ in range(n) for m in range(HAND.motors)]


def both(data: bytes, **kw) -> dict:
    """The report, checked to be the same from the batch validator and from the stream reader."""
    a = analyse_dump(data, engine="batch", **kw).to_json()
    b = analyse_dump(data, engine="reader", **kw).to_json()
    a.pop("engine"), b.pop("engine")
    assert a == b
    return a


def kinds(rep: dict) -> list[str]:
    return [p["kind"] for p in rep["problems"]]


def test_a_clean_dump_has_no_problems():
    rep = both(b"".join(rounds(50)))
    assert rep["ok"] and rep["problems"] == []
    assert rep["counts"]["frames"] == 350 and rep["order"] == list(range(7))
    assert all(rep["motors"][str(m)]["frames"] == 50 and rep["motors"][str(m)]["gaps"] == 0 for m in range(7))
    assert rep["rates"] is None  # a raw dump has no times


def test_a_lost_frame_is_a_gap_for_its_motor_at_its_place():
    frames = rounds(20)
    del frames[7 * 5 + 3]  # round 5 loses motor 3
    rep = both(b"".join(frames))
    assert kinds(rep) == ["gap"]
    gap = rep["problems"][0]
    assert "motor 3" in gap["message"] and gap["offset"] == (7 * 5 + 3) * 20  # the frame after the hole
    assert rep["motors"]["3"]["gaps"] == 1 and sum(rep["motors"][str(m)]["gaps"] for m in range(7)) == 1


def test_a_broken_frame_is_a_crc_run_and_a_gap():
    frames = rounds(10)
    broken = bytearray(frames[12])
    broken[9] ^= 0x04
    frames[12] = bytes(broken)
    rep = both(b"\x55\x55" + b"".join(frames) + frames[0][:9])
    assert sorted(set(kinds(rep))) == ["discarded", "gap"]
    runs = [(d["reason"], d["offset"], d["length"]) for d in rep["discarded"]]
    assert runs == [("noise", 0, 2), ("crc", 2 + 12 * 20, 20), ("truncated", 2 + 70 * 20, 9)]
    assert rep["motors"]["5"]["gaps"] == 1  # frame 12 is motor 5's


def test_undefined_statuses_are_problems_and_status_6_a_note():
    frames = rounds(3)
    frames[4] = MotorCmdFrame(RisMode(4, 3, 0), 0, 0, 0, 0, 0).encode()
    frames[9] = MotorCmdFrame(RisMode(2, 6, 0), 0, 0, 0, 0, 0).encode()
    rep = both(b"".join(frames))
    assert kinds(rep) == ["undefined-status"] and rep["problems"][0]["offset"] == 80
    assert [n["kind"] for n in rep["notes"]] == ["status-unnamed"]
    assert rep["statuses"] == {"FOC": 19, "status-3 (undefined)": 1, "status-6 (unnamed)": 1}


def test_an_empty_dump_and_noise_only_have_no_frames():
    assert kinds(both(b"")) == ["no-frames"]
    assert kinds(both(bytes(range(256)))) == ["discarded", "no-frames"]


@pytest.mark.parametrize("seed", range(6))
def test_random_damage_gives_the_same_report_from_both_engines(seed):
    rng = random.Random(seed)
    stream = bytearray(b"".join(rounds(30, seed=seed)))
    for _ in range(rng.randint(1, 8)):
        op = rng.random()
        at = rng.randrange(len(stream))
        if op < 0.4:
            stream[at] ^= 1 << rng.randrange(8)
        elif op < 0.7:
            del stream[at:at + rng.randint(1, 30)]
        else:
            stream[at:at] = bytes(rng.choice([0xFE, 0xEE, 0x00]) for _ in range(rng.randint(1, 6)))
    both(bytes(stream))


def test_the_cli_reports_and_exits(tmp_path, capsys):
    good, bad = tmp_path / "good.bin", tmp_path / "bad.bin"
    good.write_bytes(b"".join(rounds(5)))
    frames = rounds(5)
    del frames[3]
    bad.write_bytes(b"".join(frames))
    assert main(["capture", "validate", "--serial", str(good)]) == 0
    out = capsys.readouterr().out
    assert "OK: 0 problems" in out and "motor order on the bus: 0 1 2 3 4 5 6" in out
    assert main(["capture", "validate", "--serial", str(bad), "--json"]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert rep["ok"] is False and rep["motors"]["3"]["gaps"] == 1 and rep["file"] == str(bad)
    assert main(["capture", "validate", "--serial", str(tmp_path / "missing.bin")]) == 2
    assert "missing.bin" in capsys.readouterr().err


def test_a_raw_dump_is_read_not_mapped(tmp_path, monkeypatch):
    """A dump that shrinks while it is validated (a sniffer restarted onto the same file) would
    kill a reader that maps it with SIGBUS, and no report: the dump is read, never mapped."""
    import mmap

    def refuse(*_a, **_k):
        raise AssertionError("the serial dump was mapped: a dump that shrinks would kill the reader with SIGBUS")

    monkeypatch.setattr(mmap, "mmap", refuse)
    path = tmp_path / "dump.bin"
    path.write_bytes(b"".join(rounds(5)))
    assert validate_serial_file(path).to_json()["counts"]["frames"] == 35
    (tmp_path / "empty.bin").write_bytes(b"")
    assert validate_serial_file(tmp_path / "empty.bin").to_json()["counts"]["frames"] == 0


def test_a_pcap_that_is_not_serial_is_refused(tmp_path):
    import dpkt

    path = tmp_path / "eth.pcap"
    with open(path, "wb") as fh:
        w = dpkt.pcap.Writer(fh, linktype=1)
        w.writepkt(b"\x00" * 60, ts=1.0)
    from conformance.capture.serial_dump import SerialDumpError
    with pytest.raises(SerialDumpError, match="link type 1"):
        read_serial_dump(path)
    raw = read_serial_dump(path, "raw")  # forced raw: the file's bytes
    assert raw.format == "raw" and len(raw.data) == path.stat().st_size


# -- item 6: which CRC do the frames carry ------------------------------------------------------


def _sealed(fn, n: int = 40) -> bytes:
    return b"".join(f[:16] + fn(f[:16]).to_bytes(4, "little") for f in rounds(n))


@pytest.mark.parametrize("name", [v[0] for v in FRAME_CRC_VARIANTS])
def test_a_dump_sealed_with_a_wrong_crc_is_named(name):
    fn = next(f for n, _, f in FRAME_CRC_VARIANTS if n == name)
    rep = both(_sealed(fn))
    cv = rep["crc_variants"]
    assert rep["counts"]["frames"] == 0 and cv["failed"] == 280
    top = cv["variants"][0]
    assert top["name"] == name and top["share"] == 1.0 and cv["unexplained"] == 0
    assert f"({name})" in cv["verdict"]


@pytest.mark.parametrize("mutant, variant", [("codec_zlib_crc", "zlib"), ("codec_crc_init_zero", "init0"),
                                             ("codec_crc_wrong_span", "skip-first-word")])
def test_dumps_written_by_crc_mutants(mutant, variant):
    handler = importlib.import_module(f"fixtures.mutants.{mutant}").Handler()
    rng = np.random.default_rng(5)
    frames = []
    for i in range(300):
        args = {"motor_id": i % 7, "status": 1, "timeout": 0, "tor_des": int(rng.integers(-999, 999)),
                "spd_des": int(rng.integers(-999, 999)), "pos_des": int(rng.integers(-99999, 99999)),
                "k_pos": int(rng.integers(0, 999)), "k_spd": int(rng.integers(0, 999))}
        frames.append(bytes.fromhex(handler._frame_encode(args)["frame"]))
    good = rounds(10)  # a few correct frames too: most, not all, fail
    rep = both(b"".join(good) + b"".join(frames))
    cv = rep["crc_variants"]
    assert cv["failed"] == 300 and cv["intact"] == 70
    assert cv["variants"][0]["name"] == variant and cv["variants"][0]["frames"] == 300
    assert variant in cv["verdict"]


def test_no_diagnosis_when_most_frames_pass():
    frames = rounds(10)
    frames[0] = frames[0][:16] + b"\x00\x00\x00\x00"
    assert both(b"".join(frames))["crc_variants"] is None


def test_unknown_crc_is_said_so():
    rep = both(_sealed(lambda body: 0x12345678))
    assert rep["crc_variants"]["unexplained"] == 280 and "no known CRC variant" in rep["crc_variants"]["verdict"]


def test_validate_serial_file_reads_a_raw_file(tmp_path):
    p = tmp_path / "d.bin"
    p.write_bytes(b"".join(rounds(2)))
    assert validate_serial_file(p).ok


def test_the_example_dumps_are_what_their_script_writes(tmp_path):
    """examples/serial/*.bin (docs/capture.md's worked example) are regenerable, byte for byte."""
    import runpy
    from pathlib import Path

    here = Path(__file__).resolve().parents[1] / "examples" / "serial"
    script = runpy.run_path(str(here / "make_dumps.py"))
    assert (here / "bus.bin").read_bytes() == script["bus"]()
    assert (here / "zlib_bridge.bin").read_bytes() == script["zlib_bridge"]()
    rep = validate_serial_file(here / "bus.bin")
    assert [(p.kind, p.offset) for p in rep.problems] == [("discarded", 0), ("discarded", 1707), ("gap", 1067),
                                                         ("gap", 1727)]


# -- jpnevulator's text (recorded: examples/serial/bus.jpnevulator.txt is jpnevulator 2.3.6 reading
# -- examples/serial/bus.bin from a pty, one round per write 2 ms apart, --timing-delta=1000) -----


def test_a_jpnevulator_log_validates_like_the_raw_dump_with_times():
    from pathlib import Path

    here = Path(__file__).resolve().parents[1] / "examples" / "serial"
    raw, jpn = validate_serial_file(here / "bus.bin"), validate_serial_file(here / "bus.jpnevulator.txt")
    assert jpn.format == "jpnevulator" and jpn.counts["packets"] > 5
    assert [(p.kind, p.offset) for p in jpn.problems] == [(p.kind, p.offset) for p in raw.problems]
    assert jpn.rates is not None and jpn.rates["duration_s"] > 0 and jpn.motors[0]["rate_hz"] > 0
    assert raw.rates is None


def test_jpnevulator_text_forms(tmp_path):
    from conformance.capture.serial_dump import SerialDumpError

    frames = b"".join(rounds(2))
    hexed = "\n".join(" ".join(f"{b:02X}" for b in frames[k:k + 16]) for k in range(0, len(frames), 16))
    plain = tmp_path / "plain.txt"
    plain.write_text(hexed + "\n")
    dump = read_serial_dump(plain, "jpnevulator")  # hex lines only: no times
    assert dump.data == frames and dump.packet_times_ns is None
    timed = tmp_path / "timed.txt"
    timed.write_text("\n2026-01-02 03:04:05.000100:\n" + hexed[:47] + "\n2026-01-02 03:04:05.001100:\n" + hexed[48:])
    dump = read_serial_dump(timed)  # auto: by its first line
    assert dump.format == "jpnevulator" and dump.data == frames
    assert dump.packet_times_ns[1] - dump.packet_times_ns[0] == 1_000_000
    bad = tmp_path / "bad.txt"
    bad.write_text("2026-01-02 03:04:05.000100:\nFE EE 10 zz\n")
    with pytest.raises(SerialDumpError, match="bad.txt:2"):
        read_serial_dump(bad)
    two = tmp_path / "two.txt"
    two.write_text("2026-01-02 03:04:05.000100: ttyS0\nFE\n2026-01-02 03:04:05.000200: ttyS1\nEE\n")
    with pytest.raises(SerialDumpError, match="more than one device"):
        read_serial_dump(two)


def test_serial_captures_are_recognised(tmp_path):
    """is_serial_capture: for a validate dispatcher (pcap files go to the DDS checks otherwise)."""
    import dpkt

    from conformance.capture.pcapng_export import export_pcapng
    from conformance.capture.serial_dump import is_serial_capture

    raw = tmp_path / "d.bin"
    raw.write_bytes(b"".join(rounds(2)))
    ng, eth, user_pcap = tmp_path / "d.pcapng", tmp_path / "eth.pcap", tmp_path / "user.pcap"
    export_pcapng(raw, ng, linktype=160)
    for path, linktype in ((eth, 1), (user_pcap, 148)):
        with open(path, "wb") as fh:
            dpkt.pcap.Writer(fh, linktype=linktype).writepkt(b"\x00" * 20, ts=1.0)
    lo_ng = tmp_path / "lo.pcapng"  # what tcpdump -i lo writes: DLT_EN10MB
    with open(lo_ng, "wb") as fh:
        dpkt.pcapng.Writer(fh, linktype=1).writepkt(b"\x00" * 60, ts=1.0)
    assert not is_serial_capture(lo_ng)
    here = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "serial"
    assert is_serial_capture(ng) and is_serial_capture(user_pcap) and is_serial_capture(here / "bus.jpnevulator.txt")
    assert not is_serial_capture(eth) and not is_serial_capture(raw) and not is_serial_capture(tmp_path / "none")


def test_broadcast_frames_stay_out_of_the_round_and_foreign_ids_are_noted():
    frames = rounds(6)
    bc = MotorCmdFrame(RisMode(15, 1, 1), 0, 0, 0, 0, 0).encode()
    stream = b"".join(frames[:14]) + bc + b"".join(frames[14:]) + MotorCmdFrame(RisMode(9, 1, 0), 0, 0, 0, 0, 0).encode()
    rep = both(stream)
    assert rep["counts"]["frames_broadcast"] == 1 and rep["counts"]["frames_timeout_bit"] == 1
    assert rep["motors"]["15"]["frames"] == 1 and rep["order"] == list(range(7)) and rep["problems"] == []
    notes = [n["message"] for n in rep["notes"]]
    assert any("motor ids [9]: the Dex3-1 has 7 motors" in m for m in notes)
    assert any("motor ids [9] send too few frames" in m for m in notes)
