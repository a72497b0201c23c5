"""A bridge program whose HandCmd_ -> frames logic is the independent C implementation.

    python -m tests._c_bridge --domain N --side left --tty PATH [--profile dex3]

``dex3-conformance bridge`` (the DDS reader, the tty, the strict CDR decoding) with the frames of
each command asked of the C shim (``fixtures/c/build/dex3_shim``, ``bridge.cmd_to_frames``, built
by ``make -C fixtures/c``) instead of the reference: an error reply means no frame. Used by
tests/test_fuzz_bridge_wire.py to show the bridge-program fuzzer gives no finding on it.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

SHIM = Path(__file__).resolve().parents[1] / "fixtures" / "c" / "build" / "dex3_shim"


def make_frames(profile: str) -> Any:
    from conformance.adapters.spec import open_iut
    from conformance.bridge import BridgeRejected
    from conformance.idl import hand_cmd_to_json
    from conformance.iut import IutError

    shim = open_iut(f"process:{SHIM}")

    def frames(cmd: Any) -> list[bytes]:
        try:
            got = shim.call("bridge.cmd_to_frames", {"profile": profile, "hand_cmd": hand_cmd_to_json(cmd)})
        except IutError as exc:
            raise BridgeRejected(exc.kind, exc.message) from None
        return [bytes.fromhex(f) for f in got["frames"]]

    return frames


if __name__ == "__main__":
    from conformance.cli.bridge import main

    sys.exit(main(sys.argv[1:], make_frames, "C bridge (fixtures/c dex3_shim)"))
