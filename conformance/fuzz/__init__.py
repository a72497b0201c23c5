"""Fuzzing of Dex3 codecs, bridges and stream readers (issue 6).

Layers, each a small module:

- :mod:`conformance.strategies` (below this package, shared with the checks): Hypothesis
  strategies read from the declarations, and byte-level mutations of frames and streams;
- :mod:`~conformance.fuzz.oracles`: the finding classes and the judge of one case;
- :mod:`~conformance.fuzz.findings`: shrunk, saved, replayable findings;
- :mod:`~conformance.fuzz.campaign`: budgets, progress, example databases, settings profiles;
- :mod:`~conformance.fuzz.stateful`: a rule-based model of a hand and its bridge;
- :mod:`~conformance.fuzz.engine_atheris`: coverage-guided runs of the decoder and reader.

Nothing here imports an adapter at module import time; targets open the IUT they are given.
"""
