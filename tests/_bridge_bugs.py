"""A bridge program with one bug chosen by ``DEX3_BRIDGE_BUG``, for the oracles no wire mutant hits.

    DEX3_BRIDGE_BUG=crash python -m tests._bridge_bugs --domain N --side left --tty PATH [--profile dex3]

``dex3-conformance bridge`` with the reference frames, except for a valid command whose first
motor has q > 0 (about half of them): ``crash`` prints a line on stderr and exits 3; ``hang``
writes nothing; ``partial`` writes the frames less their last 7 bytes; ``header`` writes two noise
bytes first; ``twice`` writes the frames twice (the second set answers nothing). ``lenient``
decodes a HandCmd_ sample the strict codec refuses leniently: it reads seven motor commands
whatever the sequence length says (a hand-written decoder that trusts MOTOR_MAX), so a sample whose length is short,
which the DDS stack delivers as that many motors (a count the reference refuses), is actuated.
(Ignoring bytes after the declared members is no bug: Cyclone does the same, so the fuzzer judges
such a sample by what the stack delivered.) ``slow`` answers
right but 0.15 s late (inside the deadline: no finding). Used by
tests/test_fuzz_bridge_wire.py.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any


def make_frames(profile_name: str) -> Any:
    from conformance.bridge import cmd_to_frames
    from conformance.codec.scaling import load_profile

    profile = load_profile(profile_name)
    bug = os.environ.get("DEX3_BRIDGE_BUG", "")

    def frames(cmd: Any) -> list[bytes]:
        out = cmd_to_frames(cmd, profile)
        if not cmd.motor_cmd[0].q > 0:
            return out
        if bug == "crash":
            print("bridge bug: crash on a command with q > 0", file=sys.stderr, flush=True)
            os._exit(3)
        if bug == "hang":
            return []
        if bug == "partial":
            return [b"".join(out)[:-7]]
        if bug == "header":
            return [b"\x01\x02" + b"".join(out)]
        if bug == "twice":
            return out + out
        if bug == "slow":  # late but inside the deadline: no bug at all
            time.sleep(0.15)
        return out

    return frames


def lenient_decode(self: Any) -> Any:
    """The strict reference decoding of the sample, or, when that fails, of the sample read as
    seven motors and the reserve whatever its sequence length says."""
    from conformance.idl import cdr
    from conformance.idl.types import HandCmd_

    try:
        return cdr.decode(HandCmd_, self.cdr)
    except cdr.CdrError:
        raw = self.cdr[:4] + (7).to_bytes(4, "little") + self.cdr[8:]
        return cdr.decode(HandCmd_, raw[:8 + 28 * 7 + 16])


if __name__ == "__main__":
    from conformance.cli.bridge import main

    if os.environ.get("DEX3_BRIDGE_BUG") == "lenient":
        from conformance.adapters.dds_link import DdsSample

        DdsSample.decode = lenient_decode  # type: ignore[method-assign]

    sys.exit(main(sys.argv[1:], make_frames, f"bridge bug {os.environ.get('DEX3_BRIDGE_BUG', '')}"))
