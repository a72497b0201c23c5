"""A conforming bridge program that takes the other reading of A3 and reads samples as a typed
DDS reader does, for tests/test_fuzz_agrees.py:

    python -m tests._status6_bridge --domain N --side left --tty PATH [--profile dex3]

Written from docs/protocol.md (P-BRIDGE-1/2, A3): a status-6 command is forwarded unchanged like
LOCK/FOC (``fixtures/mutants/_lax_bridge.py`` with statuses 0, 1 and 6), and a HandCmd_ sample
is decoded as the declared members only, bytes after them ignored: what a bridge on a
cyclonedds typed reader (or the C API's ``dds_take``) gets, which never sees trailing bytes.
The suite calls it CONFORMANT (status 6 forwarded: acceptable by A3); so must the fuzzer.
"""

from __future__ import annotations

import sys
from typing import Any


def typed_decode(self: Any) -> Any:
    """The declared members of the sample: its motor commands and reserve, trailing bytes ignored."""
    from conformance.idl import cdr
    from conformance.idl.types import HandCmd_

    n = int.from_bytes(self.cdr[4:8], "little")
    return cdr.decode(HandCmd_, self.cdr[:8 + 28 * n + 16])


if __name__ == "__main__":
    from conformance.adapters.dds_link import DdsSample
    from conformance.cli.bridge import main
    from fixtures.mutants._lax_bridge import lax_frames

    DdsSample.decode = typed_decode  # type: ignore[method-assign]
    sys.exit(main(sys.argv[1:], lax_frames(check_ids=True, statuses=(0, 1, 6)), "bridge: status 6 forwarded"))
