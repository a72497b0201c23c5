"""Golden test vectors: generation, JSON Schemas, verification (issue 3, docs/vectors.md).

The vector files in ``vectors/`` are produced only by :func:`conformance.vectors.generate.generate`
from the reference codec and the project's declaration data; they are checked by
:mod:`conformance.vectors.verify` against their schemas, against the reference codec, and (with an
adapter) against an implementation under test. Nothing here does I/O except ``generate``,
``verify`` (reading files) and ``history`` (asking git).
"""
