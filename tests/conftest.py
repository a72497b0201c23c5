"""Session fixtures the test files share: the repository root on sys.path, the C fixtures built
once, and tools that must be there.

``c_build`` runs ``make -C fixtures/c`` once per session (per xdist worker; a file lock keeps
parallel workers from building into the same directory at once), so a test that needs the C shim
gets it whichever test ran first and whether or not the file runs alone.

Under pytest-xdist (``./bootstrap.sh test`` runs two workers) each worker moves its main thread,
and so every socket, thread and process its tests make, into a network namespace of its own
holding only loopback (:func:`pytest_configure`, as root): the many tests that use fixed DDS domains
and loopback ports cannot see the other worker's participants, and nothing a test sends can leave
the machine. A worker that cannot make one (not root) runs on the host's network and says so.

``require_tool(name)``: a missing external program (redis-server, chromium, idlc, ...) is a skip
on a developer's machine, shown in pytest's summary, but a failure when ``CI`` is set (``.ci/run``
runs with ``CI=true``), so CI cannot go green while silently testing less.

Hypothesis: the project's own property tests run under the profile ``dex3-tests`` (loaded here,
so by ``./bootstrap.sh test`` and ``.ci/run``): derandomised, each test's examples follow from its
own code, the same on every run and from every clone, and no example database, so what an earlier
run left in ``.hypothesis/`` replays nothing: a failure is a regression, never a new draw.
``--hypothesis-profile explore`` draws fresh examples (more where a test names no count) and keeps
its failures in ``.hypothesis/``; ``bench/explore.py`` runs it for a set time. What it finds
becomes an ``@example`` or a vector (docs/TEAM-NOTES.md). The product's own fuzzing keeps its
profiles (``conformance.fuzz.profiles``, with Hypothesis' defaults as their parent).
"""

from __future__ import annotations

import fcntl
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

# Both from Hypothesis' defaults, not from whatever profile is loaded (CI=true loads its "ci").
# No deadline and no too_slow health check: a loaded runner makes examples slow, not wrong.
_HYPOTHESIS_DEFAULT = settings.get_profile("default")
settings.register_profile("dex3-tests", parent=_HYPOTHESIS_DEFAULT, derandomize=True, database=None, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", parent=_HYPOTHESIS_DEFAULT, derandomize=False, deadline=None, max_examples=1000,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("dex3-tests")  # `--hypothesis-profile explore` loads the other one after this

ROOT = Path(__file__).resolve().parents[1]
# The mutants and IUT fixtures (fixtures/...) import as `fixtures.*` from the repository root,
# whether pytest runs as `python -m pytest` from the root (cwd on the path) or as `pytest` elsewhere.
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
C_DIR = ROOT / "fixtures" / "c"
C_BUILD = C_DIR / "build"


def pytest_configure(config: pytest.Config) -> None:
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if not worker or os.environ.get("DEX3_TEST_NETNS") == "off":
        return
    import ctypes

    from conformance.adapters.sandbox import bring_loopback_up

    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(0x40000000) != 0:  # CLONE_NEWNET, for this (the main) thread and what it starts
        print(f"{worker}: no private network namespace ({os.strerror(ctypes.get_errno())}): the workers share "
              "the host's loopback", file=sys.stderr)
        return
    bring_loopback_up()


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def require_tool(name: str, why: str) -> str:
    """The path of program ``name``; skip (developer machine) or fail (CI) when it is missing."""
    exe = shutil.which(name)
    if exe is None:
        msg = f"{name} not installed ({why}; `./bootstrap.sh test` installs it)"
        if in_ci():
            pytest.fail(f"CI: {msg}", pytrace=False)
        pytest.skip(msg)
    return exe


@pytest.fixture(scope="session")
def c_build() -> Path:
    """fixtures/c/build with everything the Makefile's ``all`` builds, up to date (fails, never
    skips, when the build fails: the Debian packages it needs are part of the test setup)."""
    C_BUILD.mkdir(exist_ok=True)
    with open(C_BUILD / ".build-lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        proc = subprocess.run(["make", "-s", "-C", str(C_DIR)], capture_output=True, text=True, timeout=600,
                              check=False)
    if proc.returncode != 0:
        pytest.fail(f"make -C fixtures/c failed (exit {proc.returncode}); are cyclonedds-dev, cyclonedds-tools "
                    f"and libcjson-dev installed?\n{proc.stderr[-2000:]}", pytrace=False)
    for exe in ("dex3_shim",):
        assert (C_BUILD / exe).is_file(), f"make -C fixtures/c did not produce build/{exe}"
    return C_BUILD


@pytest.fixture(scope="session")
def c_shim(c_build: Path) -> Path:
    return c_build / "dex3_shim"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def redis_url():
    """A real redis-server on loopback for one test (the shared fuzz example database)."""
    require_tool("redis-server", "the shared fuzz example database is tested against a real Redis")
    port = free_port()
    proc = subprocess.Popen(["redis-server", "--port", str(port), "--bind", "127.0.0.1", "--save", "",
                             "--appendonly", "no"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    pytest.fail("redis-server did not start")
                time.sleep(0.05)
        yield f"redis://127.0.0.1:{port}"
    finally:
        proc.kill()
        proc.wait(timeout=10)


def bench_script(name: str) -> Any:
    """``bench/<name>.py`` loaded as a module: tests reuse a benchmark's traffic generator."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"bench_{name}", Path(__file__).resolve().parents[1] / "bench" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
