"""A hand whose joints never move (a stuck motor driver): the simulator with its motion model
replaced by "stay where you are". Used by tests/test_report_html.py for a failing STATE-002 to
draw. Usage: python tests/shims/frozen_hand.py --domain N --side both (the ``sim`` verb's options).
"""

import sys

from conformance.sim import model


def _stuck(m, t0, t1, params, lo, hi):  # type: ignore[no-untyped-def]
    return m


if __name__ == "__main__":
    from conformance.cli import main

    model._advance_motor = _stuck
    sys.exit(main(["sim", *sys.argv[1:]]))
