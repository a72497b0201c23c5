"""Real captures: the harness's own DDS runs recorded with tcpdump on loopback, then validated offline
(``capture validate FILE.pcap``). Each case is a ``dex3-conformance run`` against a real peer (the
simulator launched as its own process, the C 0.10.2 peer of fixtures/c, mutant drivers and hands of
fixtures/mutants) while tcpdump records its domain's ports on ``lo``: a correct run has no problem
offline, and each mutant's fault is found in the file with the check id the live run reported,
at the frame of a sample that really carries the fault.

The tests run in the private network namespace of tests/conftest.py (as root), so ``lo`` carries
only this test's traffic; a missing tcpdump is a skip on a developer's machine and a failure in CI.
``DEX3_SAVE_CAPTURES=1`` writes each recording, gzip'ed, over its fixture in fixtures/captures/
(what tests/test_capture_pcap.py validates without tcpdump).
"""

from __future__ import annotations

import gzip
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from conformance.adapters.dds_domain import free_domain
from conformance.capture.pcap import read_pcap
from conformance.capture.pcap_validate import validate_traffic
from conformance.checks.observation import hold_command
from tests.conftest import require_tool

pytestmark = [pytest.mark.dds, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
CAPTURES = ROOT / "fixtures" / "captures"
PEER = ROOT / "fixtures" / "c" / "build" / "dds_peer"
EXPECTED = tomllib.loads((CAPTURES / "captures.toml").read_text())


def _mutant(name: str) -> str:
    return f"{PY} -m fixtures.mutants.{name} --domain {{domain}} --side {{side}}"


def _braces(text: str) -> str:
    return text.replace("{", "{{").replace("}", "}}")  # the launch string's placeholders are str.format's


def _small_fragments() -> str:
    from conformance.idl.cyclone_config import loopback_config

    xml = loopback_config("any")
    assert "<General>" in xml
    # Cyclone fragments a sample larger than MaxMessageSize into FragmentSize pieces
    return xml.replace("<General>", "<General><MaxMessageSize>1000B</MaxMessageSize><FragmentSize>500B</FragmentSize>", 1)


# name -> (role, side, launch, checks to run (None: the role's all), failing check ids live and offline)
CASES = {
    "sim_hand": ("hand", "left", f"{PY} -m conformance sim --domain {{domain}} --side {{side}} --rate 100", None, set()),
    # the C peer's built-in command is outside both hands' limits (CMD-004): it sends a hold instead
    "c_controller": ("controller", "right", f"{PEER} controller --domain {{domain}} --side {{side}} --count 150 "
                     f"--rate 100 --quiet --cmd {_braces(shlex.quote(json.dumps(hold_command('right', 0.4))))}", None, set()),
    # the C hand echoes every command as its state (dds_peer.c), targets beyond the limits too; with a
    # 500-byte FragmentSize its 1428-byte states travel as DATA_FRAG, reassembled offline
    "c_hand": ("hand", "left", f"env CYCLONEDDS_URI={shlex.quote(_small_fragments())} {PEER} hand --domain {{domain}} "
               "--side {side} --quiet --lifetime 20", None, {"STATE-002", "STATE-003", "STATE-005", "STATE-008"}),
    # built from an IDL with MotorCmd_ q and dq swapped: its HandCmd_ reader is a type mismatch
    "c_hand_wrong_idl": ("hand", "left", f"{PEER.with_name('dds_peer_wrong')} hand --domain {{domain}} --side {{side}} "
                         "--quiet --lifetime 10", None, {"TYPE-002", *(f"STATE-00{k}" for k in range(1, 9))}),
    "driver_nan_target": ("controller", "left", _mutant("driver_nan_target"), None, {"CMD-003"}),
    "driver_mode_ids_shifted": ("controller", "left", _mutant("driver_mode_ids_shifted"), None, {"CMD-002"}),
    "hand_pressure_scaled": ("hand", "left", _mutant("hand_pressure_scaled"), ["STATE-004", "STATE-001"],
                             {"STATE-004"}),
}


def _ports(domain: int) -> str:
    """The packets sent to ``domain``'s ports (Cyclone's default mapping: [7400 + 250 d, + 250)).
    Sent *to*, not from: Cyclone sends from an ephemeral port, which may fall in another domain's
    range, so ``udp portrange`` also caught a concurrent run's samples (a CMD-002 of the
    mode-shifted driver, recorded in the NaN driver's capture on a fresh-clone CI run)."""
    base = 7400 + 250 * domain
    return f"udp dst portrange {base}-{base + 249}"


def record(out: Path, domain: int, argv: list[str], *, iface: str = "lo") -> subprocess.CompletedProcess[str]:
    """Run ``argv`` while tcpdump records ``domain``'s traffic on ``iface`` into ``out``."""
    tcpdump = require_tool("tcpdump", "the pcap tests record real DDS traffic")
    err = out.with_suffix(".tcpdump")
    with open(err, "w") as fh:
        cap = subprocess.Popen([tcpdump, "--immediate-mode", "-U", "-B", "32768", "-i", iface, "-w", str(out), _ports(domain)],
                               stdout=subprocess.DEVNULL, stderr=fh)
    try:
        deadline = time.monotonic() + 10
        while "listening on" not in err.read_text() and time.monotonic() < deadline:
            assert cap.poll() is None, err.read_text()
            time.sleep(0.05)
        assert "listening on" in err.read_text(), err.read_text()
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        proc = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=90, check=False)
        time.sleep(0.3)  # the last packets reach the capture
    finally:
        cap.send_signal(signal.SIGINT)
        try:
            cap.wait(timeout=10)
        except subprocess.TimeoutExpired:
            cap.kill()
            cap.wait(timeout=5)
    assert out.exists() and out.stat().st_size > 24, err.read_text()
    proc.stderr += "\n" + err.read_text()  # tcpdump's counts ("packets dropped by kernel") for the messages
    return proc


def _run_case(tmp: Path, name: str) -> tuple[str, set[str], dict, Path]:
    role, side, launch, checks, _ = CASES[name]
    d = free_domain()
    report = tmp / f"{name}.json"
    argv = [PY, "-m", "conformance", "run", "--no-sandbox", "--role", role, "--no-progress",
            "--iut", f"dds:role={role},side={side},domain={d}", "--iut-opt", f"launch={launch}",
            "--report-json", str(report)]
    for c in checks or []:
        argv += ["--check", c]
    pcap = tmp / f"{name}.pcap"
    proc = record(pcap, d, argv)
    assert report.exists(), proc.stderr[-3000:]
    (tmp / f"{name}.log").write_text(proc.stderr)
    live = json.loads(report.read_text())
    failing = {r["id"] for r in live["results"] if r["verdict"] not in ("passed", "acceptable", "skipped")}
    return name, failing, live, pcap


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory, c_build: Path) -> dict[str, tuple[set[str], dict, Path]]:
    require_tool("tcpdump", "the pcap tests record real DDS traffic")
    tmp = tmp_path_factory.mktemp("pcap")
    with ThreadPoolExecutor(max_workers=2) as pool:  # 2 cores shared: two runs at a time
        done = list(pool.map(lambda n: _run_case(tmp, n), CASES))
    out = {name: (failing, live, pcap) for name, failing, live, pcap in done}
    if os.environ.get("DEX3_SAVE_CAPTURES") == "1":
        for name, (_, _, pcap) in out.items():
            with open(pcap, "rb") as src, gzip.open(CAPTURES / f"{name}.pcap.gz", "wb", compresslevel=9) as dst:
                shutil.copyfileobj(src, dst)
    return out


# Checks offline judges on more of the run than live: a live check judges its own plan's
# observation, a capture holds every plan's samples. The C echo hand answers the hand-timeout plan's
# six-motor command (STATE-008's, one per rule of P-BRIDGE-2) with six motor states: offline
# STATE-001 sees them, live STATE-001 judges the hand plan's states only (the next work on streaming
# rules, issue 26, is where one rule should see one stream).
OFFLINE_ONLY = {"c_hand": {"STATE-001"}}


@pytest.mark.parametrize("name", list(CASES))
def test_a_recorded_run_is_judged_offline_as_it_was_live(recorded, name):
    live_failing, live, pcap = recorded[name]
    want = CASES[name][4]
    offline_want = want | OFFLINE_ONLY.get(name, set())
    assert offline_want == set(EXPECTED[name]["failing"]), "fixtures/captures/captures.toml says otherwise"
    assert live_failing == want, f"the live run itself: {live_failing} (expected {want})"
    report = validate_traffic(read_pcap(pcap))
    offline_failing = {c.check for c in report.failures}
    assert offline_failing == offline_want, ([c.to_json() for c in report.failures], pcap.with_suffix(".log").read_text()[-500:])
    assert not report.problems, report.problems
    judged = {c.check for c in report.checks if c.verdict == "passed"}
    ran = {r["id"] for r in live["results"] if r["verdict"] == "passed"}
    # what passed live passes offline (STATE-005 needs the timeout plan's quiet end, there in full runs)
    assert ran - judged <= {"STATE-005"} | OFFLINE_ONLY.get(name, set()), (ran - judged, [c.to_json() for c in report.checks])
    tr = read_pcap(pcap)
    for c in report.failures:  # the frame named is the failing sample's, or the mismatching endpoint's SEDP
        assert c.frame is not None and c.writer, c.to_json()
        if c.verdict == "type-mismatch":
            assert c.frame in {f for f, ep in tr.endpoints if ep.guid == c.writer}, c.to_json()
        else:
            assert c.frame in {s.frame for s in tr.samples if s.writer == c.writer}, c.to_json()


def test_the_c_peer_and_the_simulator_are_recorded_with_their_samples(recorded):
    _, _, pcap = recorded["c_controller"]
    tr = read_pcap(pcap)
    report = validate_traffic(tr)
    (driver,) = [w for w in report.writers if not w.harness and w.topic == "rt/dex3/right/cmd"]
    assert driver.samples == 150 and 80 < driver.rate_hz < 120  # --count 150 --rate 100
    _, _, pcap = recorded["c_hand"]
    report = validate_traffic(read_pcap(pcap))
    (hand,) = [w for w in report.writers if not w.harness and w.topic == "rt/dex3/left/state"]
    assert hand.fragmented == hand.samples > 100, hand.to_json()  # every state came as DATA_FRAG pieces
    assert report.counts["samples_reassembled"] >= hand.samples and not report.problems
    _, _, pcap = recorded["sim_hand"]
    report = validate_traffic(read_pcap(pcap))
    (hand,) = [w for w in report.writers if not w.harness and w.topic == "rt/dex3/left/state"]
    assert 80 < hand.rate_hz < 120 and hand.samples > 100  # --rate 100


def test_a_capture_of_any_interface_is_linux_cooked_and_reads_the_same(tmp_path, c_build):
    """tcpdump -i any writes Linux cooked (SLL2 on Debian 12's libpcap) frames: same samples."""
    d = free_domain()
    argv = [PY, "-m", "conformance", "run", "--no-sandbox", "--role", "controller", "--no-progress",
            "--iut", f"dds:role=controller,side=left,domain={d}", "--iut-opt",
            f"launch={_mutant('driver_nan_target')}", "--check", "CMD-003"]
    pcap = tmp_path / "any.pcap"
    record(pcap, d, argv, iface="any")
    tr = read_pcap(pcap)
    assert tr.link_types & {"linux-sll", "linux-sll2"}, tr.link_types
    report = validate_traffic(tr)
    assert {c.check for c in report.failures} == {"CMD-003"}


def test_a_driver_without_a_state_reader_gets_the_state_checks_skipped_not_failed(tmp_path):
    """A writer sends samples only to matched readers (issue 24 item 5): a driver that publishes
    HandCmd_ and reads no HandState_ (fixtures/iuts/slow_driver.py at 100 Hz), recorded beside the
    simulator as the hand, puts no state on the wire. Offline its commands are judged and pass; the
    hand's sample checks are skipped because discovery shows no reader, never failed as "the IUT
    published nothing"; TYPE-002 is still judged from the hand's SEDP."""
    from conformance.idl.cyclone_config import loopback_config

    d = free_domain()
    ready = tmp_path / "sim.out"
    sim = f"{PY} -m conformance sim --domain {d} --side left --rate 100 --duration 30 >{ready}"
    wait = f"i=0; until grep -q ready {ready} || [ $i -ge 300 ]; do sleep 0.1; i=$((i+1)); done"  # bounded: 30 s
    driver = (f"env CYCLONEDDS_URI={shlex.quote(loopback_config(d))} {PY} -m fixtures.iuts.slow_driver --domain {d} "
              "--side left --period 0.01 --count 100 --delay 0.5")  # the delay: discovery first
    pcap = tmp_path / "no_state_reader.pcap"
    proc = record(pcap, d, ["sh", "-c", f"{sim} & {wait}; {driver}; kill $!; wait"])
    tr = read_pcap(pcap)
    assert {ep.topic for _, ep in tr.endpoints if ep.kind == "reader"} == {"rt/dex3/left/cmd"}, proc.stderr[-2000:]
    report = validate_traffic(tr)
    assert report.counts["samples_HandCmd_"] > 20 and report.counts["samples_HandState_"] == 0, report.counts
    verdicts = {c.check: c for c in report.checks}
    assert {c: v.verdict for c, v in verdicts.items() if c.startswith(("CMD", "TYPE"))} == \
        {c: "passed" for c in ("TYPE-001", "TYPE-002", *(f"CMD-00{k}" for k in range(1, 9)))}, \
        [c.to_json() for c in report.checks]
    for k in (1, 2, 3, 4, 5, 6, 7):
        c = verdicts[f"STATE-00{k}"]
        assert c.verdict == "skipped" and c.detail.startswith(
            "no reader of HandState_ on rt/dex3/left/state appears in the capture's discovery: DDS sent no states"), \
            c.to_json()
    assert report.ok and not report.failures
    assert validate_traffic(tr, lazy=False).to_json() == report.to_json()
