"""The IUT spec string: scheme registry, options, and the in-process ``python:`` adapter."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from conformance.adapters import spec
from conformance.adapters.spec import (
    IutSpecError,
    open_iut,
    parse_options,
    register_scheme,
    split_spec,
)
from conformance.iut import (
    IutCrashed,
    IutError,
    IutProtocolError,
    IutRestartsExhausted,
    IutUnreachable,
)

REF = "python:conformance.shim.reference:ReferenceHandler"


class Flaky:
    """A handler that crashes on 'crash', returns junk on 'junk'/'bytes', refuses 'no'."""

    instances = 0

    def __init__(self) -> None:
        Flaky.instances += 1
        self.calls = 0

    def handle(self, op: str, args: dict) -> dict:
        self.calls += 1
        if op == "hello":
            return {"name": "flaky", "version": "0", "ops": ["echo"]}
        if op == "crash":
            raise ZeroDivisionError("boom")
        if op == "junk":
            return ["not", "a", "dict"]  # type: ignore[return-value]
        if op == "bytes":
            return {"data": b"\x00"}
        if op == "no":
            raise IutError("invalid", "said no")
        return {"echo": args, "calls": self.calls}


FLAKY_INSTANCE = Flaky()


def test_split_spec() -> None:
    assert split_spec("sim") == ("sim", "")
    assert split_spec("process:./shim --a b:c") == ("process", "./shim --a b:c")
    assert split_spec(REF) == ("python", "conformance.shim.reference:ReferenceHandler")
    with pytest.raises(IutSpecError):
        split_spec(":x")


def test_unknown_scheme_and_unknown_option_are_configuration_errors() -> None:
    with pytest.raises(IutSpecError, match="unknown IUT scheme"):
        open_iut("carrier-pigeon:x")
    with pytest.raises(IutSpecError, match="does not take"):
        open_iut(REF, baud=9600)
    with pytest.raises(IutSpecError, match="MODULE:OBJECT"):
        open_iut("python:conformance.shim.reference")


def test_pluggable_schemes_are_registered() -> None:
    assert {"sim", "dds", "python", "process", "serial"} <= set(spec.schemes())


def test_register_scheme_adds_one_entry() -> None:
    seen = {}

    def factory(body: str, **options: object) -> str:
        seen.update(body=body, **options)
        return "adapter"

    register_scheme("testscheme", factory)
    try:
        assert open_iut("testscheme:a=1,b", x=2) == "adapter"
        assert seen == {"body": "a=1,b", "x": 2}
        with pytest.raises(ValueError):
            register_scheme("testscheme", factory)
        register_scheme("testscheme", factory, replace=True)
    finally:
        spec._SCHEMES.pop("testscheme", None)


def test_parse_options() -> None:
    assert parse_options(["baud=115200", "timeout=0.5", "capture=a.jsonl", "strict=true"]) == {
        "baud": 115200, "timeout": 0.5, "capture": "a.jsonl", "strict": True}
    with pytest.raises(IutSpecError):
        parse_options(["novalue"])
    # only the --allow-hardware flag aims at hardware, never an option spelled in any other way
    for pair in ("allow-hardware=true", "allow_hardware=1"):
        with pytest.raises(IutSpecError, match="--allow-hardware on the command line"):
            parse_options([pair])


def test_reference_handler_in_process() -> None:
    with open_iut(REF) as iut:
        hello = iut.hello()
        assert "frame.decode" in hello.ops and hello.name
        assert iut.call("mode.pack", {"motor_id": 3, "status": 1, "timeout": 1}) == {"mode": 0x93}
        with pytest.raises(IutError) as exc:
            iut.call("frame.decode", {"frame": "00" * 20})
        assert exc.value.kind == "header"
        with pytest.raises(IutError) as exc:
            iut.call("no.such.op", {})
        assert exc.value.kind == "unsupported"
        replies = iut.call_many([("crc32", {"data": "00000000"}), ("crc32", {"data": "zz"})])
        assert replies[0].result == {"crc": 0xC704DD7B}
        assert isinstance(replies[1].error, IutError) and replies[1].error.kind == "invalid"
    iut.close()  # idempotent


def test_unimportable_module_is_unreachable() -> None:
    with pytest.raises(IutUnreachable):
        open_iut("python:no_such_module_xyz:Handler")
    with pytest.raises(IutUnreachable):
        open_iut("python:conformance.shim.reference:NoSuchThing")


def test_handler_exception_is_crash_with_request_and_restart() -> None:
    before = Flaky.instances
    with open_iut("python:test_adapter_spec:Flaky") as iut:
        assert iut.call("echo", {"a": 1}) == {"echo": {"a": 1}, "calls": 1}
        with pytest.raises(IutCrashed) as exc:
            iut.call("crash", {"n": 2})
        assert exc.value.last_request == {"id": 2, "op": "crash", "args": {"n": 2}}
        assert "ZeroDivisionError" in str(exc.value)
        assert iut.restarts == 1 and Flaky.instances == before + 2
        # A fresh instance: its call count starts again.
        assert iut.call("echo", {}) == {"echo": {}, "calls": 1}
        with pytest.raises(IutProtocolError):
            iut.call("junk", {})
        with pytest.raises(IutProtocolError, match="not JSON"):
            iut.call("bytes", {})


def test_instance_object_is_kept_across_failures() -> None:
    with open_iut("python:test_adapter_spec:FLAKY_INSTANCE", max_restarts=1) as iut:
        assert iut.hello().ops == frozenset({"echo"})
        with pytest.raises(IutError):
            iut.call("no", {})
        calls = FLAKY_INSTANCE.calls
        with pytest.raises(IutCrashed):
            iut.call("crash", {})
        assert iut.call("echo", {"x": 1}) == {"echo": {"x": 1}, "calls": calls + 2}
        with pytest.raises(IutCrashed):
            iut.call("crash", {})
        # The budget is used up: calls are charged as crashed (not sent) until the next budget
        with pytest.raises(IutRestartsExhausted, match="restart budget used up"):
            iut.call("echo", {})
        iut.new_budget()
        assert iut.call("echo", {})["echo"] == {}


def test_python_modules_in_the_current_directory_are_importable(tmp_path):
    # The console script does not put the CWD on sys.path; a user's own shim module must still load.
    import subprocess

    (tmp_path / "my_team_shim.py").write_text(
        "from conformance.shim.reference import ReferenceHandler\n"
        "class Handler(ReferenceHandler):\n    name = 'my team'\n")
    script = Path(sys.executable).with_name("dex3-conformance")
    r = subprocess.run([str(script), "run", "--iut", "python:my_team_shim:Handler", "-k", "MODE", "--no-progress"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "my team" in r.stdout


def test_the_reference_spec_from_before_the_move_says_where_it_went() -> None:
    # findings and CI scripts written before issue 10 name conformance.adapters.reference: exit 2
    # with the new spec, not "cannot import" (exit 3, as if the IUT were broken)
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "conformance", "run", "--iut",
                        "python:conformance.adapters.reference:ReferenceHandler", "--check", "CRC-001"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "python:conformance.shim.reference:ReferenceHandler" in r.stderr
