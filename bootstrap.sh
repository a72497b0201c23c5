#!/usr/bin/env bash
# Set everything up on a fresh Debian machine (as root), then run one job:
#   ./bootstrap.sh suite [ARGS]   the conformance suite against the built-in simulated hand
#   ./bootstrap.sh test  [ARGS]   the whole test suite (pytest)
# Idempotent: it installs only what is missing. The virtual environment is ./.venv.
set -euo pipefail
cd "$(dirname "$0")"
job=${1:-}
[ $# -gt 0 ] && shift
case "$job" in suite|test) ;; *) echo "usage: $0 suite|test [args...]" >&2; exit 2;; esac

say() { printf '\033[1m[bootstrap]\033[0m %s\n' "$*" >&2; }

# --- system packages (Debian) --------------------------------------------------------------
missing=()
have() { command -v "$1" >/dev/null 2>&1; }
pick_python() {
  for py in python3.11 python3; do
    if have "$py" && "$py" -c 'import sys, venv, ensurepip; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
      echo "$py"; return 0
    fi
  done
  return 1
}
PY=$(pick_python || true)
[ -n "$PY" ] || missing+=(python3 python3-venv)
have cc || missing+=(gcc libc6-dev)
have make || missing+=(make)
[ -f /usr/include/cjson/cJSON.h ] || missing+=(libcjson-dev)
[ -f /usr/include/dds/dds.h ] || missing+=(cyclonedds-dev)
have idlc || missing+=(cyclonedds-tools)
if [ "$job" = test ]; then
  have redis-server || missing+=(redis-server)
  have chromium || missing+=(chromium)
  # real captures (docs/capture.md): tcpdump records the tests' DDS traffic on lo, tshark reads it back
  have tcpdump || missing+=(tcpdump)
  have tshark || missing+=(tshark)
  # Unitree's Python SDK peers (examples/sdk): cyclonedds 0.10.2 builds from source (Python headers),
  # and the SDK-without-an-interface test makes a network namespace of its own (unshare, ip).
  if [ -z "$PY" ] || ! "$PY" -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))'; then
    missing+=(python3-dev)
  fi
  have unshare || missing+=(util-linux)
  have ip || missing+=(iproute2)
  # the second DDS stack (fixtures/fastdds): eProsima Fast DDS 2.9, type support made by fastddsgen
  [ -f /usr/include/fastdds/dds/domain/DomainParticipant.hpp ] || missing+=(libfastrtps-dev)
  [ -f /usr/include/fastcdr/Cdr.h ] || missing+=(libfastcdr-dev)
  have fastddsgen || missing+=(fastddsgen)
  have java || missing+=(default-jre-headless)  # fastddsgen is a Java program
  have cmake || missing+=(cmake)
  have g++ || missing+=(g++)
fi
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "missing Debian packages: ${missing[*]} (run as root, or: sudo apt-get install ${missing[*]})" >&2
    exit 2
  fi
  say "installing Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
  PY=$(pick_python)
fi

# --- the project's virtual environment -------------------------------------------------------
if [ ! -x .venv/bin/python ]; then
  say "creating .venv with $PY"
  "$PY" -m venv .venv
fi
stamp=.venv/.dex3-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  say "installing the project and its dependencies into .venv"
  .venv/bin/python -m pip install -q --disable-pip-version-check -e '.[test]'
  echo "$want" > "$stamp"
fi

# --- the C fixtures (independent codec, shim, DDS peer) ---------------------------------------
if [ -f fixtures/c/Makefile ]; then
  make -s -C fixtures/c
fi

# --- the Fast DDS driver and hand (fixtures/fastdds), cached in fixtures/fastdds/build -----------
# A failure here does not stop the run: tests/test_fastdds.py fails (under CI) with the build's output.
if [ "$job" = test ]; then
  fixtures/fastdds/build.sh || say "the Fast DDS driver and hand could not be built: the Fast DDS tests will fail"
fi

# --- Unitree's Python SDK in its own cached venv (.venv-sdk), for the SDK peer tests ---------------
# A failure here does not stop the run: tests/test_dds_sdk.py reruns the script and fails with its
# output, so CI reports exactly why the SDK could not be installed.
if [ "$job" = test ]; then
  fixtures/sdk/venv.sh >/dev/null || say "Unitree's Python SDK environment (.venv-sdk) could not be built: the SDK peer tests will fail"
fi

# --- a local wheelhouse of the harness's dependencies, for tests/test_wheel.py ---------------------
# The wheel test installs the built wheel into a fresh virtual environment as a user would, but from
# these files (pip --no-index), so it needs no network while it runs (tests may run in a private
# network namespace). Refreshed when pyproject.toml changes.
if [ "$job" = test ]; then
  wh=.wheelhouse
  if [ ! -f "$wh/.stamp" ] || [ "$(cat "$wh/.stamp")" != "$want" ]; then
    say "downloading the dependencies' wheels into $wh (for the installed-wheel test)"
    deps=$(.venv/bin/python -c 'import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]))')
    # shellcheck disable=SC2086
    .venv/bin/python -m pip download -q --disable-pip-version-check --only-binary=:all: -d "$wh" \
      $deps pytest "setuptools>=68" wheel && echo "$want" > "$wh/.stamp"
  fi
fi

# --- the job -----------------------------------------------------------------------------------
case "$job" in
  suite)
    exec .venv/bin/dex3-conformance run "$@"
    ;;
  test)
    set +e
    # Two workers, one test file each at a time (module fixtures stay single), each in a private
    # network namespace (tests/conftest.py): most tests wait on DDS, pty and process timing, not
    # the CPU. `./bootstrap.sh test -n 0` runs them in one process.
    workers=(-n 2 --dist loadfile)
    for a in "$@"; do case "$a" in -n|-n*|--numprocesses*) workers=() ;; esac; done
    .venv/bin/python -m pytest "${workers[@]}" "$@"
    rc=$?
    set -e
    # pytest exits 5 when it collected no tests: that is a failure here, never a pass.
    if [ $rc -eq 5 ]; then echo "bootstrap: pytest collected no tests" >&2; exit 1; fi
    exit $rc
    ;;
esac
