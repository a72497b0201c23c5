"""A second DDS stack: the Fast DDS 2.9 driver and hand of fixtures/fastdds (issue 24, item 4).

Type support from fastddsgen without type objects: the endpoints announce no XTypes type
information and Cyclone matches them by name only. Each peer runs once, as ``dex3-conformance run``
would run it, while tcpdump records its domain's traffic (tests/test_capture_pcap_live.py's
``record``); the same recording is then validated offline:

- the driver passes the controller role and the hand the hand role; TYPE-001/002 are *acceptable*
  (matched by name only, docs/protocol.md A27), never passed with equal identifiers;
- the build with MotorCmd_ q and dq swapped is CONFORMANT with TYPE-001 acceptable by default and
  fails TYPE-001 under ``--accept type-info=required``;
- every capture validates offline with the live verdicts;
- the hand role's stderr holds no flood of Cyclone's ``deserialization ... failed`` lines (the
  harness's legacy-layout reader must not be matched by name alone to a peer it cannot decode).

A missing Fast DDS build (packages not installed) is a skip on a developer's machine and a failure
under CI (``require_tool``); a build that fails is a failure.
"""

from __future__ import annotations

import fcntl
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from conformance.adapters.dds_domain import free_domain
from conformance.capture.pcap import read_pcap
from conformance.capture.pcap_validate import validate_traffic
from tests.conftest import require_tool
from tests.test_capture_pcap_live import record

pytestmark = [pytest.mark.dds]
ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
FASTDDS = ROOT / "fixtures" / "fastdds"
FLOOD = "deserialization"

# name -> (role, program, extra run arguments, recorded)
CASES = {
    "driver": ("controller", "dex3_fastdds", [], True),
    "hand": ("hand", "dex3_fastdds", [], True),
    "swapped": ("controller", "dex3_fastdds_swapped", [], True),
    "swapped_required": ("controller", "dex3_fastdds_swapped", ["--accept", "type-info=required"], False),
}


@pytest.fixture(scope="module")
def fastdds_build() -> Path:
    """fixtures/fastdds/build, up to date (./bootstrap.sh test built it: this is a cached no-op)."""
    for tool, why in (("fastddsgen", "generates the Fast DDS type support"), ("cmake", "builds fixtures/fastdds")):
        require_tool(tool, why)
    if not Path("/usr/include/fastdds/dds/domain/DomainParticipant.hpp").exists():
        require_tool("libfastrtps-dev (fastdds/dds/domain/DomainParticipant.hpp)", "the Fast DDS library")
    (FASTDDS / "build").mkdir(exist_ok=True)
    with open(FASTDDS / "build" / ".build-lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        proc = subprocess.run([str(FASTDDS / "build.sh")], capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, f"fixtures/fastdds/build.sh failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return FASTDDS / "build"


def _run(tmp: Path, build: Path, name: str) -> dict:
    role, program, extra, recorded = CASES[name]
    peer_role = "driver" if role == "controller" else "hand"
    d = free_domain()
    report = tmp / f"{name}.json"
    launch = f"{build / program} {peer_role} --domain {{domain}} --side {{side}} --lifetime 20"
    argv = [PY, "-m", "conformance", "run", "--no-sandbox", "--role", role, "--no-progress",
            "--iut", f"dds:role={role},side=left,domain={d}", "--iut-opt", f"launch={launch}",
            "--report-json", str(report), *extra]
    pcap = tmp / f"{name}.pcap"
    if recorded:
        proc = record(pcap, d, argv)
    else:
        proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=90, check=False)
    # no report (a usage error, exit 2): each test on this run fails with the stderr, the others run
    live = json.loads(report.read_text())["results"] if report.exists() else []
    return {"rc": proc.returncode, "stderr": proc.stderr, "live": {r["id"]: r for r in live},
            "pcap": pcap if recorded else None}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory, fastdds_build: Path) -> dict[str, dict]:
    require_tool("tcpdump", "the Fast DDS runs are recorded for the offline checks")
    tmp = tmp_path_factory.mktemp("fastdds")
    with ThreadPoolExecutor(max_workers=2) as pool:  # 2 cores shared: two runs at a time
        return dict(zip(CASES, pool.map(lambda n: _run(tmp, fastdds_build, n), CASES)))


def _verdicts(run: dict) -> dict[str, str]:
    assert run["live"], f"the run wrote no report (exit {run['rc']}): {run['stderr'][-2000:]}"
    return {k: r["verdict"] for k, r in run["live"].items()}


@pytest.mark.parametrize("name, type_check", [("driver", "TYPE-001"), ("hand", "TYPE-002"), ("swapped", "TYPE-001")])
def test_the_fast_dds_peers_conform_with_name_only_types_acceptable(runs, name, type_check):
    run = runs[name]
    v = _verdicts(run)
    assert run["rc"] == 0, (v, run["stderr"][-2000:])
    assert v.pop(type_check) == "acceptable", run["live"][type_check]["message"]
    assert set(v.values()) == {"passed"}, v
    msg = run["live"][type_check]["message"]
    assert "matched by name only" in msg and "mis-decoded silently" in msg
    assert "identifiers equal the reference" not in msg


def test_the_swapped_build_fails_type_001_when_type_information_is_required(runs):
    run = runs["swapped_required"]
    v = _verdicts(run)
    assert run["rc"] == 1, (v, run["stderr"][-2000:])
    assert v.pop("TYPE-001") == "failed" and set(v.values()) == {"passed"}, v
    assert "type-info=required" in run["live"]["TYPE-001"]["message"]


@pytest.mark.parametrize("name", [n for n, c in CASES.items() if c[3]])
def test_a_fast_dds_capture_validates_offline_with_the_live_verdicts(runs, name):
    run = runs[name]
    report = validate_traffic(read_pcap(run["pcap"]))
    assert not report.problems, report.problems
    offline = {c.check: c.verdict for c in report.checks if c.side == "left"}
    live = _verdicts(run)
    # STATE-005 needs the timeout plan's quiet end to be judged offline (tests/test_capture_pcap_live.py)
    differ = {k: (live[k], offline.get(k)) for k in live if offline.get(k) != live[k]
              and not (k == "STATE-005" and offline.get(k) == "skipped")}
    assert not differ, (differ, [c.to_json() for c in report.checks])
    assert not report.failures


def test_the_hand_role_prints_no_flood_of_cyclone_deserialization_errors(runs):
    lines = [line for line in runs["hand"]["stderr"].splitlines() if FLOOD in line]
    assert len(lines) <= 1, f"{len(lines)} lines like: {lines[:2]}"


def _fast_dds_submessages(pcap: Path) -> set[int]:
    """The submessage ids of the RTPS messages from vendor 1.15 (eProsima) in a capture on lo."""
    import dpkt

    ids: set[int] = set()
    with open(pcap, "rb") as fh:
        for _, buf in dpkt.pcap.Reader(fh):
            ip = dpkt.ethernet.Ethernet(buf).data
            if not isinstance(ip, dpkt.ip.IP) or not isinstance(ip.data, dpkt.udp.UDP):
                continue
            p = bytes(ip.data.data)
            if p[:4] != b"RTPS" or p[6:8] != b"\x01\x0f":
                continue
            i = 20  # the header: "RTPS", version, vendor, GUID prefix
            while i + 4 <= len(p):
                sid, flags = p[i], p[i + 1]
                n = int.from_bytes(p[i + 2:i + 4], "little" if flags & 1 else "big")
                ids.add(sid)
                if n == 0:  # the last submessage runs to the end of the message
                    break
                i += 4 + n
    return ids


def test_what_docs_dds_md_says_fast_dds_sends(runs):
    """docs/dds.md's interoperability table: vendor id 1.15, DATA after INFO_DST, a vendor-specific
    submessage 0x80; no type information (every endpoint name-only)."""
    ids = _fast_dds_submessages(runs["driver"]["pcap"])
    assert {0x15, 0x0E, 0x80} <= ids, sorted(hex(i) for i in ids)  # DATA, INFO_DST, vendor-specific
    for name, check in (("driver", "TYPE-001"), ("hand", "TYPE-002")):
        seen = runs[name]["live"][check]["measurements"]["endpoints"]
        assert seen and all(e["status"] == "name-only" and e["minimal"] is None for e in seen), seen
