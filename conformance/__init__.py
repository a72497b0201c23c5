"""dex3-conformance: protocol conformance, fuzzing and golden vectors for the Unitree Dex3-1 hand.

The core (``conformance.codec``, ``conformance.hand``, ``conformance.idl``, the checks) does no I/O;
adapters do all of it.
"""

__version__ = "0.1.0"
