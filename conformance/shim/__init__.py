"""The shim protocol (docs/iut-protocol.md), pure: no I/O anywhere in this package.

``protocol`` (requests and replies as data), ``session`` (the pipelined conversation with one
shim, sans I/O: bytes in, replies out), ``ops`` (the operation table), ``values`` (the one JSON
convention for float fields), ``reference`` (the reference handler and its declared variants),
``outcome`` (what a request came back with, as the checks and the fuzzer judge it) and
``examples`` (one valid request per operation, from the docs). The adapters pump bytes.
"""
