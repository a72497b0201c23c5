"""Unitree's own Python SDK (PyPI ``unitree-sdk2``, package ``unitree_sdk2py``, on its pinned
cyclonedds-python 0.10.2 built against Debian's Cyclone DDS 0.10.2) as a real peer of the harness:
a driver and a hand written the SDK's way (examples/sdk) are judged by ``dex3-conformance run``
through the ``dds:`` adapter, launched from the SDK's own virtual environment ``.venv-sdk``
(fixtures/sdk/venv.sh builds it once; the README's test command builds it before the suite).

If that environment cannot be built the tests FAIL with the build's output (never skip): the SDK
as a peer is part of CI. The SDK without an interface argument lets Cyclone pick the first
Ethernet interface and multicast on it, so that case runs only inside a network namespace this
test creates holding nothing but loopback, and refuses to run anywhere else. Domains 61..63.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.checks.catalogue import CATALOGUE
from conformance.cli import main

pytestmark = [pytest.mark.dds]

ROOT = Path(__file__).resolve().parents[1]
SDK = ROOT / "fixtures" / "sdk"  # venv.sh and the pins
EXAMPLES = ROOT / "examples" / "sdk"  # the SDK peers, shipped as examples
VENV_PY = ROOT / ".venv-sdk" / "bin" / "python"
DRIVER, HAND = EXAMPLES / "driver.py", EXAMPLES / "hand.py"
CONTROLLER_CHECKS = {s.id for s in CATALOGUE if s.role == "controller"}
HAND_CHECKS = {s.id for s in CATALOGUE if s.role == "hand"}  # every hand-role check of the catalogue
FAST = ["--no-progress", "--color", "never"]

# Run the rest of the command line only where this process's network namespace holds nothing but
# lo (asked of the kernel: /sys/class/net shows the namespace sysfs was mounted in); exit 97 else.
LOOPBACK_ONLY_EXEC = ("import os, socket, sys\n"
                      "names = [n for _, n in socket.if_nameindex()]\n"
                      "if names != ['lo']:\n"
                      "    sys.exit(f'refusing to run the SDK without an interface: interfaces {names}')\n"
                      "os.execv(sys.argv[1], sys.argv[1:])\n")


@pytest.fixture(scope="module")
def sdk_python() -> Path:
    """The SDK's interpreter; builds .venv-sdk if missing or stale (a few seconds), else instant."""
    proc = subprocess.run([str(SDK / "venv.sh")], check=False, capture_output=True, text=True, timeout=900)
    if proc.returncode != 0 or not VENV_PY.exists():
        pytest.fail(f"building the SDK's virtual environment failed (fixtures/sdk/venv.sh, exit {proc.returncode}): "
                    f"Unitree's Python SDK cannot be a peer here\n--- stdout\n{proc.stdout[-3000:]}\n"
                    f"--- stderr\n{proc.stderr[-5000:]}")
    return VENV_PY


def launch(py: Path, program: Path, *args: str) -> str:
    return " ".join([str(py), str(program), "--domain", "{domain}", "--side", "{side}", *args])


def run_cli(tmp_path: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "report.json"
    code = main(["run", *args, "--report-json", str(out), *FAST])
    return code, (json.loads(out.read_text()) if out.exists() else {})


def verdicts(report: dict) -> dict[str, str]:
    return {r["id"]: r["verdict"] for r in report.get("results", [])}


def test_the_sdk_env_is_unitrees_sdk_on_cyclonedds_0_10_2_linked_to_debians_library(sdk_python):
    probe = ("import sys; sys.path.insert(0, sys.argv[1]); from _sdk import import_sdk; import_sdk()\n"
             "import importlib.metadata as md, cyclonedds.__library__ as lib, cyclonedds.idl.types as t\n"
             "import os; print(md.version('cyclonedds'), md.version('unitree-sdk2'), os.path.realpath(lib.library_path),"
             " hasattr(t, 'byte'))")
    out = subprocess.run([str(sdk_python), "-c", probe, str(EXAMPLES)], check=True, capture_output=True, text=True,
                         timeout=60).stdout.split()
    assert out[:2] == ["0.10.2", "1.0.1"]
    assert out[2].startswith("/usr/lib/") and out[2].endswith("libddsc.so.0.10.2")  # Debian's, not a bundled one
    assert out[3] == "False"  # 0.10.x has no types.byte: its types.uint8 is TK_BYTE, IDL octet


def test_a_driver_written_the_sdks_way_passes_the_controller_role(tmp_path, sdk_python):
    spec = f"dds:role=controller,side=left,domain=61,launch={launch(sdk_python, DRIVER, '--interface', 'lo')}"
    code, report = run_cli(tmp_path, "--iut", spec)
    assert verdicts(report) == dict.fromkeys(CONTROLLER_CHECKS, "passed"), json.dumps(report.get("results"), indent=1)
    assert code == 0 and report["conformant"]


def test_the_sdk_driver_on_the_other_hands_topic_fails_the_controller_role(tmp_path, sdk_python):
    # the same SDK driver, started as the right hand's driver while the run expects the left one:
    # the judging of SDK peers can fail (CMD-007, naming the topic the commands came on)
    spec = f"dds:role=controller,side=left,domain=62,launch={launch(sdk_python, DRIVER, '--interface', 'lo')}"
    code, report = run_cli(tmp_path, "--iut", spec.replace("--side {side}", "--side right"))
    v = verdicts(report)
    assert code == 1 and v["TYPE-001"] == "passed" and v["CMD-007"] == "failed"
    (cmd7,) = [r for r in report["results"] if r["id"] == "CMD-007"]
    assert "right" in json.dumps(cmd7)


def test_a_hand_written_the_sdks_way_passes_the_hand_role(tmp_path, sdk_python):
    spec = f"dds:role=hand,side=left,domain=63,launch={launch(sdk_python, HAND, '--interface', 'lo')}"
    code, report = run_cli(tmp_path, "--iut", spec)
    assert verdicts(report) == dict.fromkeys(HAND_CHECKS, "passed"), json.dumps(report.get("results"), indent=1)
    assert code == 0 and report["conformant"]


def _unshare() -> list[str]:
    if os.geteuid() != 0 or shutil.which("unshare") is None or shutil.which("ip") is None:
        pytest.fail("the SDK-without-an-interface test needs root, unshare and ip (util-linux, iproute2) to make a "
                    "network namespace holding only loopback; it never runs in the host's namespace")
    return ["unshare", "--net", "--"]


def test_the_sdk_programs_refuse_to_start_without_an_interface_beside_other_interfaces(sdk_python):
    # A namespace of our own with a veth pair (both ends inside it, down, no address: nothing can
    # leave): the driver must refuse before the SDK makes a participant.
    script = ('ip link add sdkv0 type veth peer name sdkv1 || exit 90\n'
              'exec "$@"')
    proc = subprocess.run([*_unshare(), "bash", "-c", script, "ns", str(sdk_python), str(DRIVER), "--domain", "64"],
                          check=False, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "refusing to start the SDK without --interface" in proc.stderr and "ready" not in proc.stdout


def test_the_sdk_driver_without_an_interface_in_a_loopback_only_namespace(tmp_path, sdk_python):
    """``ChannelFactoryInitialize(domain)`` (no interface): the SDK's own Cyclone configuration
    (autodetermine, multicast default) replaces the harness's ``{config}``; with nothing but ``lo``
    in the namespace Cyclone 0.10.2 settles on lo, the harness's unicast discovery finds it and the
    driver is judged as with ``"lo"``: conformant. (On a host with an Ethernet interface the SDK
    would pick that one instead: never tried here.)"""
    # what the SDK does on its own: Cyclone 0.10.2 settles on lo and says it disables multicast
    script = 'ip link set lo up || exit 90\nexec "$@"'
    alone = subprocess.run([*_unshare(), "bash", "-c", script, "ns", sys.executable, "-c", LOOPBACK_ONLY_EXEC,
                            str(sdk_python), str(DRIVER), "--domain", "61", "--lifetime", "0.3"],
                           check=False, capture_output=True, text=True, timeout=60)
    assert alone.returncode == 0, alone.stderr
    assert 'selected interface "lo" is not multicast-capable: disabling multicast' in alone.stderr
    assert json.loads(alone.stdout.splitlines()[0]) == {"event": "ready", "domain": 61, "side": "left",
                                                        "interface": None}
    # and what the harness says about it
    out = tmp_path / "report.json"
    spec = f"dds:role=controller,side=left,domain=61,launch={launch(sdk_python, DRIVER)}"
    cli = [sys.executable, "-m", "conformance", "run", "--iut", spec, "--report-json", str(out), *FAST]
    proc = subprocess.run([*_unshare(), "bash", "-c", script, "ns", sys.executable, "-c", LOOPBACK_ONLY_EXEC, *cli],
                          check=False, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert "refusing" not in proc.stderr, proc.stderr
    report = json.loads(out.read_text())
    assert verdicts(report) == dict.fromkeys(CONTROLLER_CHECKS, "passed"), proc.stdout[-3000:]
    assert proc.returncode == 0 and "CONFORMANT" in proc.stdout


def test_the_loopback_only_guard_refuses_a_namespace_with_other_interfaces():
    # the guard above, in a namespace of our own that holds a (down, addressless) veth pair
    script = 'ip link add sdkv0 type veth peer name sdkv1 || exit 90\nexec "$@"'
    proc = subprocess.run([*_unshare(), "bash", "-c", script, "ns", sys.executable, "-c", LOOPBACK_ONLY_EXEC,
                           "/bin/echo", "ran"], check=False, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 1 and "refusing to run the SDK without an interface" in proc.stderr
    assert "ran" not in proc.stdout
