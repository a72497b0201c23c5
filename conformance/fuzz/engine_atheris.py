"""Coverage-guided fuzzing with atheris (libFuzzer) of the frame decoder and the stream reader.

``dex3-conformance fuzz --engine atheris --target codec|reader [--iut python:MODULE:OBJECT]``
runs libFuzzer in a child process (libFuzzer ends its process when it stops), with the
``conformance`` package instrumented for coverage; libFuzzer's own status lines (``cov:``, ``ft:``,
``exec/s``) are the live coverage display. Each input is judged by the same oracles as the
Hypothesis engine: an exception that escapes is a crash; a disagreement with the reference
decoder or reader raises :class:`Disagreement`. A crashing input is written by libFuzzer to the
findings directory and turned into a finding there (replayable with ``fuzz replay``).

- ``codec``: the input is one candidate frame, given to ``frame.decode`` of the IUT (a
  ``python:`` handler, default the reference handler) and to the reference decoder;
- ``reader``: the first byte chooses how the rest is split across reads; the chunks go to the
  IUT reader class (default the reference :class:`~conformance.codec.reader.FrameReader`), whose
  events must equal the reference's and account for every byte once.
- ``request`` (child only: ``python -m conformance.fuzz.engine_atheris --target request
  [CORPUS]``): the input is one request line given to the Python shim's
  :func:`conformance.shim_server.answer` over a handler (default the reference handler); the
  property is that every line gets a reply object and nothing escapes (an exception is a crash).
  :func:`request_seed_corpus` writes one valid request per op to start from.
"""

from __future__ import annotations

import argparse
import glob
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

READER_DEFAULT = "python:conformance.codec.reader:FrameReader"
CODEC_DEFAULT = "python:conformance.shim.reference:ReferenceHandler"


class Disagreement(AssertionError):
    """The IUT and the reference disagree on one input."""


def _load(spec: str) -> Any:
    from conformance.adapters.inprocess import load_object

    return load_object(spec.partition(":")[2])


def codec_one_input(iut: Any) -> Any:
    from conformance.iut import IutError
    from conformance.shim.reference import ReferenceHandler

    ref = ReferenceHandler()

    def one(data: bytes) -> None:
        args = {"frame": data.hex()}

        def outcome(h: Any) -> tuple[str, Any]:
            try:
                return "ok", h.handle("frame.decode", dict(args))
            except IutError as exc:
                return "error", exc.kind
        exp, got = outcome(ref), outcome(iut)
        if exp != got:
            raise Disagreement(f"frame {data.hex()}: reference {exp}, IUT {got}")
    return one


def request_one_input(handler: Any) -> Any:
    """The property "every request line is answered with a result or an error, never raises"."""
    import json

    from conformance.shim_server import answer

    def one(data: bytes) -> None:
        reply, _stop = answer(handler, data)
        if reply.get("ok") is not True and reply.get("ok") is not False:
            raise Disagreement(f"line {data[:80]!r}: the reply has no boolean ok: {reply!r}")
        json.dumps(reply, allow_nan=False)  # and the reply can be written
    return one


def request_seed_corpus(folder: Path) -> Path:
    """One file per request of :func:`~conformance.shim.examples.every_op_round`."""
    import json

    from conformance.shim.examples import every_op_round

    folder.mkdir(parents=True, exist_ok=True)
    for i, (op, args) in enumerate(every_op_round()):
        (folder / f"seed-{i:02d}").write_text(json.dumps({"id": i, "op": op, "args": args}))
    return folder


def reader_chunks(data: bytes) -> tuple[bytes, ...]:
    """How a reader input is read: byte 0 says how many of the next bytes are cut offsets."""
    from conformance.strategies.mutators import split

    return split(data[1:], list(data[1: 1 + data[0] % 8])) if data else ()


def reader_one_input(reader_cls: Any) -> Any:
    from conformance.codec.reader import FrameReader
    from conformance.fuzz.targets import events_json, read_stream
    from conformance.strategies.cases import StreamCase

    def one(data: bytes) -> None:
        if not data:
            return
        case = StreamCase(reader_chunks(data))
        exp = events_json(read_stream(FrameReader(), case))
        got = events_json(read_stream(reader_cls(), case))
        if exp != got:
            raise Disagreement(f"stream {case.data.hex()} split {[len(c) for c in case.chunks]}: events differ")
        if sum(len(bytes.fromhex(e.get("frame") or e.get("discarded"))) for e in exp) != len(case.data):
            raise Disagreement("the reference reader lost or duplicated bytes")
    return one


def child_main(argv: list[str]) -> None:
    """In the child: instrument, build the one-input function, hand over to libFuzzer."""
    import atheris

    ap = argparse.ArgumentParser()
    ap.add_argument("--target", choices=["codec", "reader", "request"])
    ap.add_argument("--iut")
    ns, libfuzzer_args = ap.parse_known_args(argv)
    with atheris.instrument_imports(include=["conformance"]):
        import conformance.codec.frame
        import conformance.codec.reader
        import conformance.idl.jsonmap
        import conformance.shim.reference
        import conformance.shim_server  # noqa: F401
    obj = _load(ns.iut)
    if ns.target == "reader":
        one = reader_one_input(obj)
    else:
        handler = obj() if isinstance(obj, type) else obj
        one = codec_one_input(handler) if ns.target == "codec" else request_one_input(handler)
    atheris.Setup([sys.argv[0], *libfuzzer_args], one)
    atheris.Fuzz()


def run_atheris(target: str, *, iut: str | None = None, budget_s: float | None = None, runs: int | None = None,
                seed: int | None = None, findings: str | None = None, quiet: bool = False) -> int:
    """Run libFuzzer in a child for the budget; 1 if it found something (saved as findings)."""
    from conformance.fuzz.findings import Finding, FindingStore

    if target not in ("codec", "reader"):
        print("--engine atheris fuzzes --target codec (the frame decoder) or reader", file=sys.stderr)
        return 2
    store = FindingStore(findings)
    art = store.root / "atheris"
    art.mkdir(parents=True, exist_ok=True)
    iut = iut or (CODEC_DEFAULT if target == "codec" else READER_DEFAULT)
    budget = int(budget_s) if budget_s else (None if runs else 10)
    cmd = [sys.executable, "-m", "conformance.fuzz.engine_atheris", "--target", target, "--iut", iut,
           f"-artifact_prefix={art}/", "-print_final_stats=1", "-max_len=64"]
    if budget:
        cmd.append(f"-max_total_time={budget}")
    if runs:
        cmd.append(f"-runs={runs}")
    if seed is not None:
        cmd.append(f"-seed={seed}")
    before = set(glob.glob(str(art / "crash-*")))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [os.getcwd(), os.environ.get("PYTHONPATH")])))
    # Bounded: libFuzzer stops itself at max_total_time; the margin covers start-up and the final report.
    proc = subprocess.run(cmd, env=env, stderr=subprocess.PIPE if quiet else None, timeout=(budget or 60) + 60)
    new = sorted(set(glob.glob(str(art / "crash-*"))) - before)
    for path in new:
        data = Path(path).read_bytes()
        case = ({"op": "frame.decode", "args": {"frame": data.hex()}, "tags": ["atheris"]} if target == "codec"
                else {"chunks": [c.hex() for c in reader_chunks(data)], "tags": ["atheris"]})
        f = Finding(cls="crash", signature=f"atheris:{target}:{Path(path).name[:14]}", detail="libFuzzer crash input",
                    target=target, iut=iut, case=case, expected={}, got={}, seed=seed, mode="atheris")
        f = _judged(f)
        store.save(f)
        print(f"[atheris] {target} input {data.hex()[:80]}\n    replay: {f.replay_command(store.root)}")
    if proc.returncode not in (0, 1, 70, 77) and not new:
        return 2
    return 1 if new else 0


def _judged(f: Any) -> Any:
    """The finding with the class, signature and outcomes the oracles give its input (so a
    replay through the Hypothesis engine's targets reports the same signature)."""
    from conformance.fuzz.campaign import replay
    from conformance.fuzz.findings import Finding

    try:
        obs = replay(f)
    except Exception:  # noqa: BLE001 - keep the raw libFuzzer finding if the IUT cannot be reopened
        return f
    if obs.flag is None:
        return f
    d = f.to_json()
    d.update(cls=obs.flag.cls.value, signature=obs.flag.signature, detail=obs.flag.detail,
             expected=obs.flag.expected, got=obs.flag.got, id="")
    return Finding.from_json(d)


if __name__ == "__main__":
    child_main(sys.argv[1:])
