"""capture replay over DDS: a capture of the harness as controller, sent again to a hand IUT, with
real Cyclone participants on loopback and the simulator as a child process."""

from __future__ import annotations

import sys
import time

import pytest

from conformance.adapters.dds_domain import free_domain
from conformance.adapters.spec import open_iut
from conformance.cli import main
from conformance.idl.types import make_hand_cmd

pytestmark = pytest.mark.dds
SIM = f"{sys.executable} -m conformance sim --domain {{domain}} --side {{side}} --rate 100 --state-topic"


def _record(path, state_topic: str) -> None:
    with open_iut(f"dds:role=hand,side=left,domain={free_domain()},launch={SIM} {state_topic}",
                  capture=str(path)) as iut:
        iut.discover(timeout=15)
        for i in range(10):
            iut.publish(make_hand_cmd(q=-0.02 * i, kp=0.01))
            time.sleep(0.03)
        time.sleep(0.2)


def test_a_dds_capture_replays_to_a_hand_and_a_changed_hand_is_told_apart(tmp_path, capsys):
    cap = tmp_path / "dds.jsonl"
    _record(cap, "sdk")  # the SDK's state topic name, rt/lf/dex3/left/state
    same = main(["capture", "replay", str(cap), "--iut",
                 f"dds:role=hand,side=left,domain={free_domain()},launch={SIM} sdk"])
    out = capsys.readouterr().out
    assert same == 0, out
    assert "dds_tx_replayed: 10" in out and "dds_rx_replayed:rt/lf/dex3/left/state" in out
    # The same commands to a hand that publishes on the seed's topic name instead: no state where
    # the capture saw it.
    changed = main(["capture", "replay", str(cap), "--iut",
                    f"dds:role=hand,side=left,domain={free_domain()},launch={SIM} seed"])
    out = capsys.readouterr().out
    assert changed == 1 and "DIFF" in out and "rt/lf/dex3/left/state" in out, out
