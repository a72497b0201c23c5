"""The fuzz targets as Hypothesis tests HypoFuzz collects (``hypothesis fuzz``; issue 13).

    DEX3_FUZZ_IUT=python:my_pkg.shim:Handler DEX3_FUZZ_DB=redis://127.0.0.1:6379/0 \\
        hypothesis fuzz -n 4 --host 127.0.0.1 -- --rootdir DIR DIR/hypofuzz_targets.py

(``DIR`` is this file's folder; ``dex3-conformance fuzz --engine hypofuzz`` builds exactly this
command line: :mod:`conformance.fuzz.hypofuzz_engine`.) Each test draws one genome (a base case
and a seed), expands it into a batch exactly as ``dex3-conformance fuzz`` does, and judges every
case with the same oracles; a finding is saved to the same findings store and then raised, so
HypoFuzz shrinks it and keeps it in the example database (which a Redis database shares between
hosts). Everything here is configured by environment variables (read once per process; see
:class:`~conformance.fuzz.hypofuzz_engine.HypofuzzConfig`), or by the pytest options of the
project's plugin where given (``--dex3-fuzz-iut SPEC``, ``--dex3-fuzz-iut-opt K=V``,
``--dex3-findings DIR``, ``--dex3-fuzz-profile``); the database is the one of the Hypothesis
settings profile loaded below (``DEX3_FUZZ_DB``), because HypoFuzz fuzzes only tests whose
database is the default one. Plain ``pytest`` runs these tests too, as ordinary Hypothesis tests.

Tests: ``test_codec[OP]`` (one per codec op, so a bug in one op stops only that op's test: HypoFuzz
stops fuzzing a test at its first failure), ``test_bridge`` (the shim op ``bridge.cmd_to_frames``)
and ``test_reader`` (a stream reader class, ``DEX3_FUZZ_READER``). A test whose op the IUT does
not offer skips itself. Keep the test functions' source stable: HypoFuzz keys a test's corpus by
its node id and source, so a change starts that test's corpus afresh.
"""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conformance.fuzz import hypofuzz_engine as engine
from conformance.strategies.requests import TARGET_OPS

engine.load_settings_profile()  # the example database HypoFuzz uses: DEX3_FUZZ_DB


@pytest.fixture
def harness(request):
    # The IUT is opened here (once per process), so an IUT that cannot be opened fails the test's
    # setup, which HypoFuzz reports as a fatal error of the test, never as a finding.
    return engine.harness(request.function.__name__.removeprefix("test_"), engine.pytest_overrides(request.config))


@pytest.mark.parametrize("op", TARGET_OPS["codec"])
@given(data=st.data())
def test_codec(harness, op, data):
    harness.fuzz_one(data, op)


@given(data=st.data())
def test_bridge(harness, data):
    harness.fuzz_one(data)


@given(data=st.data())
def test_reader(harness, data):
    harness.fuzz_one(data)
