"""Things a user following the docs literally hit (issue 16), each fixed in the code."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.adapters.dds_config import check_network_envelope
from conformance.adapters.launch import LaunchedPeer
from conformance.adapters.spec import IutSpecError
from conformance.idl.cyclone_config import loopback_config

ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "conformance"]


def test_a_launched_dex3_conformance_is_this_harness_without_an_activated_venv(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}
    env["PATH"] = "/usr/bin:/bin"  # no .venv/bin: as after a fresh clone without activation
    peer = LaunchedPeer("sh -c 'command -v dex3-conformance > {out}'", env=env, out=str(tmp_path / "where"))
    try:
        peer.proc.wait(timeout=10)
    finally:
        peer.stop()
    assert (tmp_path / "where").read_text().strip() == str(Path(sys.executable).parent / "dex3-conformance")


def test_the_domain_range_message_names_the_default_range():
    with pytest.raises(IutSpecError, match=r"outside 1\.\.232 \(0, the robot's, only with --allow-hardware\)"):
        check_network_envelope(233, "lo", ("127.0.0.1",), allow_hardware=False)
    with pytest.raises(IutSpecError, match=r"outside 0\.\.232"):
        check_network_envelope(233, "lo", ("127.0.0.1",), allow_hardware=True)


def test_cyclone_config_prints_the_loopback_config_and_refuses_domain_0():
    r = subprocess.run([*CLI, "cyclone-config", "--domain", "9", "--export"], capture_output=True, text=True,
                       timeout=60, check=False)
    assert r.returncode == 0 and r.stdout.startswith("export CYCLONEDDS_URI='<CycloneDDS><Domain Id=\"9\">"), r
    assert "<NetworkInterface name=\"lo\"/>" in r.stdout and "<AllowMulticast>false</AllowMulticast>" in r.stdout
    r = subprocess.run([*CLI, "cyclone-config", "--domain", "0"], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 2 and "robot's DDS domain" in r.stderr and not r.stdout


def test_vectors_verify_reads_a_relative_file_from_dir(tmp_path):
    r = subprocess.run([*CLI, "vectors", "verify", "--dir", str(ROOT / "vectors"), "crc.json"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120, check=False,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0 and "crc.json" in r.stdout and "PASS" in r.stdout, r.stdout + r.stderr


def test_a_process_iut_in_pyproject_is_relative_to_that_file(tmp_path, monkeypatch):
    import shutil

    from conformance.cli import main

    (tmp_path / "build").mkdir()
    shutil.copy(ROOT / "examples/python/codec_shim.py", tmp_path / "build" / "shim.py")
    (tmp_path / "pyproject.toml").write_text('[tool.dex3-conformance]\niut = "process:build/shim.py --fast"\n'
                                             'check = ["MODE-001", "CRC-001"]\n')
    sub = tmp_path / "src" / "deeper"
    sub.mkdir(parents=True)
    monkeypatch.chdir(sub)
    assert main(["run", "--no-progress"]) == 0  # found from a subdirectory
    (tmp_path / "pyproject.toml").write_text('[tool.dex3-conformance]\niut = "process:build/none.py"\n')
    assert main(["run", "--no-progress"]) == 3  # and a wrong path is still the IUT's absence, not a pass


def test_the_profile_skip_names_the_profile_not_its_path(tmp_path, capsys):
    from conformance.cli import main

    rotor = (ROOT / "conformance/data/profiles/dex3.toml").read_text("utf-8").replace('name = "dex3"', 'name = "ours"')
    (tmp_path / "ours.toml").write_text(rotor)
    main(["run", "--iut", "python:conformance.shim.reference:ReferenceHandler", "--check", "VEC-004",
          "--profile", str(tmp_path / "ours.toml"), "--no-progress"])
    # the file it lacks is named for the profile's name; the path appears only in the command that makes it
    [line] = [ln for ln in capsys.readouterr().out.splitlines() if "no golden vector file" in ln]
    assert "scaling_ours.json" in line
    assert line.count(str(tmp_path)) == 1 and f"--profile {tmp_path / 'ours.toml'} --out DIR" in line


def test_replay_db_brings_back_every_stored_finding(tmp_path):
    """Issue 16 item 8: worker A's findings all come back in worker B (--replay-db), not only one."""
    import json

    def worker(name, *args, db="db"):
        r = subprocess.run([*CLI, "fuzz", "--iut", "python:fixtures.mutants.codec_wraps_around:Handler", "--mode",
                            "nightly", "--findings", str(tmp_path / name), "--db", str(tmp_path / db), "--json",
                            *args], cwd=ROOT, capture_output=True, text=True, timeout=120, check=False,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)))
        assert r.returncode in (0, 1), r.stderr[-2000:]
        return {f["signature"]: f["id"] for f in json.loads(r.stdout.strip().splitlines()[-1])["findings"]}

    # random (nightly) exploration: 4000 cases once found none of this mutant's bugs in CI, so more
    a = worker("a", "--cases", "16000")
    assert len(a) >= 2, f"worker A found {len(a)} bug(s): the test needs several to mean anything"
    b = worker("b", "--replay-db")
    # every stored bug comes back (the replay passes may also surface another bug that a stored
    # example holds beside the one it was stored for: more, never fewer)
    assert set(a) <= set(b), set(a) - set(b)
    # B's bugs came out of the database, not from exploring: --replay-db against an empty database
    # finds nothing. (Not "the same finding ids": one stored example holds several of this mutant's
    # bugs, and B, replaying them in the database's order, may meet each bug first in another
    # stored example than A saved it from; seen in a fresh-clone CI run, every bug back, no id shared.)
    assert worker("c", "--replay-db", db="empty-db") == {}


@pytest.mark.dds
def test_sim_prints_the_line_a_driver_needs_to_join_it():
    r = subprocess.run([*CLI, "sim", "--domain", "57", "--side", "left", "--duration", "0.3"], capture_output=True,
                       text=True, timeout=60, check=False)
    assert r.returncode == 0, r.stderr
    [line] = [ln for ln in r.stderr.splitlines() if "CYCLONEDDS_URI" in ln]
    assert line.endswith("export CYCLONEDDS_URI='" + loopback_config(57) + "'")
    assert r.stdout.splitlines()[0].startswith('{"event": "ready"')
