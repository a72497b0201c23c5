"""The project's own property tests are reproducible (issue 25): pytest loads the derandomised
``dex3-tests`` profile (tests/conftest.py), so two runs of a property test, in fresh processes,
draw the same examples, whatever an earlier run left in ``.hypothesis/``; ``--hypothesis-profile
explore`` draws fresh ones. The product's fuzz profiles keep their own randomness."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as hst

ROOT = Path(__file__).resolve().parents[1]
PROBE_ENV = "DEX3_HYPOTHESIS_PROBE"


@settings(max_examples=20)
@given(xs=hst.lists(hst.integers(), max_size=4), word=hst.text(max_size=4))
def test_a_probe_records_what_it_draws(xs, word):
    """Drawn like any of the project's property tests (the count only, the rest from the profile);
    records its examples to the file ``$DEX3_HYPOTHESIS_PROBE`` names, for the test below."""
    out = os.environ.get(PROBE_ENV)
    if out:
        with open(out, "a") as fh:
            fh.write(f"{xs!r} {word!r}\n")


def _draws(tmp_path: Path, name: str, *args: str) -> list[str]:
    """The probe's examples in a fresh pytest process with the project's conftest (and only the
    Hypothesis plugin: a second each)."""
    out = tmp_path / name
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env.update({PROBE_ENV: str(out), "DEX3_TEST_NETNS": "off",  # no network here: no namespace
                "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"})
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "_hypothesis_pytestplugin",
                           *args, f"tests/{Path(__file__).name}::test_a_probe_records_what_it_draws"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return out.read_text().splitlines()


def test_two_runs_of_a_property_test_draw_the_same_examples(tmp_path):
    first, second = _draws(tmp_path, "1"), _draws(tmp_path, "2")
    assert len(first) >= 10 and first == second, (first, second)
    fresh = _draws(tmp_path, "3", "--hypothesis-profile", "explore")
    assert fresh != first  # exploring draws what the profile of the tests never does


def test_the_tests_profile_has_no_database_and_the_fuzz_profiles_keep_their_own():
    """No example database: what an earlier run saved in .hypothesis/ does not replay (a forced
    seed would ignore it too, but a database-less profile says so). The product's campaigns
    derive from Hypothesis' defaults, not from the profile the tests loaded."""
    from conformance.fuzz.profiles import profile

    assert settings.get_current_profile_name() in ("dex3-tests", "explore")
    tests = settings.get_profile("dex3-tests")
    assert tests.derandomize and tests.database is None
    nightly, ci = profile("nightly"), profile("ci")
    assert not nightly.derandomize and nightly.database is not None  # Hypothesis' default directory
    assert ci.derandomize and ci.database is None
    assert nightly.max_examples == ci.max_examples == settings.get_profile("default").max_examples


def test_bench_explore_runs_a_round_with_fresh_randomness(tmp_path):
    """bench/explore.py (docs/TEAM-NOTES.md): one round (``--minutes 0``) of the probe, explored."""
    out = tmp_path / "drawn"
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env.update({PROBE_ENV: str(out), "DEX3_TEST_NETNS": "off", "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"})
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "explore.py"), "--minutes", "0", "-p", "no:xdist",
                           "-p", "_hypothesis_pytestplugin", f"tests/{Path(__file__).name}::test_a_probe_records_what_it_draws"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0 and "explore: round 1 passed" in proc.stderr, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert len(out.read_text().splitlines()) == 20
