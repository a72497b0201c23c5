"""What one vector asks of an implementation under test, and how its replies are judged.

An :class:`IutCase` is a few shim requests plus a judge. A judge returns normally when the replies
agree with the vector, raises :class:`Mismatch` (the IUT is wrong) or :class:`Skipped` (the IUT
said ``unsupported`` for an op). The helpers below are the only ways judges read replies.

``IutCase.variants`` maps a declarable variant (``"rounding=nearest-away"``, the ``--accept``
spelling) to a judge of the answer that variant gives, taken from the vector itself (the scaling
vectors' ``rawByRounding``); a runner that was told the IUT declares it may call that judge after
the main one raised :class:`Mismatch`, and a pass there makes the vector *acceptable*.

:func:`judge_vectors` is the one loop that sends cases to an IUT and judges their replies; the
suite's vector checks (``conformance.suite.kinds.vectors``) and ``vectors verify --iut``
(``conformance.vectors.verify``) both fold its :class:`Judged` records.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from conformance.iut import AnswersShimOps, IutBroken, IutError, IutFailure, IutUnreachable, Reply, cause_of
from conformance.shim.protocol import dodged_unsupported
from conformance.shim.values import f64_from_json
from conformance.vectors.fmt import f64_bits


class Mismatch(Exception):
    """The IUT's reply disagrees with the vector."""


class Skipped(Exception):
    """The IUT does not support an op this vector needs."""


Judge = Callable[[list[Reply]], None]


@dataclass
class IutCase:
    tc_id: int
    requests: list[tuple[str, dict[str, Any]]]
    judge: Judge
    variants: dict[str, Judge] = field(default_factory=dict)  # "key=value" -> judge of that variant's answer


def with_profile_arg(cases: list[IutCase], profile_arg: str) -> list[IutCase]:
    """The same cases with every request's ``profile`` argument replaced by ``profile_arg`` (how the
    run names the profile to the IUT, e.g. a TOML path, where the file holds the profile's name)."""
    return [IutCase(c.tc_id, [(op, {**a, "profile": profile_arg} if "profile" in a else a) for op, a in c.requests],
                    c.judge, c.variants) for c in cases]


def problems_per_test(doc: dict[str, Any], file: str, judge: Callable[[dict[str, Any], dict[str, Any]], None],
                      catch: tuple[type[Exception], ...] = (Mismatch,)) -> list[Problem]:
    """``judge(group, test)`` for every test of ``doc``; an exception of a ``catch`` type becomes a
    Problem of that test (of ``file``), anything else propagates."""
    out: list[Problem] = []
    for g in doc["testGroups"]:
        for t in g["tests"]:
            try:
                judge(g, t)
            except catch as exc:
                out.append(Problem(file, t["tcId"], str(exc)))
    return out


def expect_reference_error(call: Callable[[], Any], error: type[Exception], kind: str,
                           otherwise: str | Callable[[Any], str]) -> None:
    """Mismatch unless ``call()`` raises ``error`` with this ``kind``; if it returns instead, the
    Mismatch says ``otherwise`` (or ``otherwise(result)``)."""
    try:
        result = call()
    except error as exc:
        if exc.kind != kind:  # type: ignore[attr-defined]
            raise Mismatch(f"reference error kind is {exc.kind!r}") from None  # type: ignore[attr-defined]
        return
    raise Mismatch(otherwise if isinstance(otherwise, str) else otherwise(result))


def replies_by_case(iut: AnswersShimOps, cases: list[IutCase], chunk: int) -> Iterator[tuple[IutCase, list[Reply]]]:
    """Each case with its replies, the requests pipelined ``chunk`` cases per ``iut.call_many``.

    Lazy: a chunk is sent only when the caller has consumed the previous one."""
    for start in range(0, len(cases), chunk):
        part = cases[start:start + chunk]
        replies = iut.call_many([r for c in part for r in c.requests])
        i = 0
        for c in part:
            yield c, replies[i:i + len(c.requests)]
            i += len(c.requests)


PASSED, SKIPPED, MISMATCH, DODGED, BROKEN = "passed", "skipped", "mismatch", "dodged", "broken"


@dataclass
class Judged:
    """One vector judged on the IUT's replies. ``status``:

    - ``passed``: the judge accepted the replies;
    - ``skipped``: ``unsupported`` where a shim may refuse (an optional override, another profile,
      an over-long sequence: ``conformance.shim.protocol.unsupported_allowed``);
    - ``dodged``: ``unsupported`` to an input the protocol defines for a listed op (a failure);
    - ``mismatch``: the replies disagree with the vector (a declared variant may still explain
      them: ``IutCase.variants``);
    - ``broken``: a reply is a transport failure (``broken``, its first such reply's error): the
      vector is not judged, it fails with that failure's verdict.

    ``detail`` says why for every status but ``passed`` and ``skipped``."""

    case: IutCase
    replies: list[Reply]
    status: str
    detail: str = ""
    broken: IutFailure | IutUnreachable | None = None


def judge_replies(case: IutCase, replies: list[Reply]) -> Judged:
    """One vector's :class:`Judged` from its replies (see there)."""
    broken = next((r.error for r in replies if isinstance(r.error, IutBroken)), None)
    if broken is not None:
        return Judged(case, replies, BROKEN, f"{cause_of(broken)}: {broken}", broken)
    try:
        case.judge(replies)
    except Skipped:
        dodged = dodged_unsupported(case.requests, replies)
        if dodged is None:
            return Judged(case, replies, SKIPPED)
        return Judged(case, replies, DODGED, dodged)
    except Mismatch as exc:
        return Judged(case, replies, MISMATCH, str(exc))
    return Judged(case, replies, PASSED)


def judge_vectors(iut: Any, cases: list[IutCase], chunk: int) -> Iterator[Judged]:
    """Each case sent to ``iut`` (pipelined ``chunk`` cases per ``call_many``, lazily:
    :func:`replies_by_case`) and judged (:func:`judge_replies`), in order."""
    for c, mine in replies_by_case(iut, cases, chunk):
        yield judge_replies(c, mine)


@dataclass(frozen=True)
class Problem:
    """One disagreement: ``tc_id`` is None for a file-level problem."""

    file: str
    tc_id: int | None
    message: str

    def __str__(self) -> str:
        where = f"{self.file} tcId {self.tc_id}" if self.tc_id is not None else self.file
        return f"{where}: {self.message}"


def result_of(reply: Reply) -> dict[str, Any]:
    """The result of an ok reply; Skipped for ``unsupported``; Mismatch for any other error."""
    err = reply.error
    if err is None:
        assert reply.result is not None
        return reply.result
    if isinstance(err, IutError):
        if err.kind == "unsupported":
            raise Skipped(str(err))
        raise Mismatch(f"expected a result, got error {err.kind!r}: {err.message}")
    if isinstance(err, IutBroken):
        raise Mismatch(f"{cause_of(err)}: {err}")
    raise Mismatch(f"{type(err).__name__}: {err}")


def expect_result(reply: Reply, expected: dict[str, Any]) -> dict[str, Any]:
    """The result, after checking each key of ``expected`` equals (ints, strings, bools)."""
    res = result_of(reply)
    for key, want in expected.items():
        got = res.get(key)
        if isinstance(got, bool) != isinstance(want, bool) or got != want:
            raise Mismatch(f"{key}: expected {want!r}, got {got!r}")
    return res


def expect_f64(res: dict[str, Any], key: str, want_bits: str) -> None:
    """``res[key]`` is the double with these IEEE-754 bits (a number or 'nan'/'inf'/'-inf')."""
    try:
        got = f64_bits(f64_from_json(res.get(key)))
    except ValueError:
        raise Mismatch(f"{key}: expected a number, got {res.get(key)!r}") from None
    if got != want_bits:
        raise Mismatch(f"{key}: expected bits {want_bits}, got {got} ({res.get(key)!r})")


def expect_error(reply: Reply, kinds: tuple[str, ...] | None = None) -> None:
    """An error reply (of one of ``kinds`` if given). ``unsupported`` is Skipped unless listed."""
    err = reply.error
    if err is None:
        raise Mismatch(f"expected an error{' ' + '/'.join(kinds) if kinds else ''}, got result {reply.result!r}")
    if isinstance(err, IutBroken):
        raise Mismatch(f"{cause_of(err)}: {err}")
    if isinstance(err, IutError):
        if kinds is not None and err.kind in kinds:
            return
        if err.kind == "unsupported":
            raise Skipped(str(err))
        if kinds is not None:
            raise Mismatch(f"expected error kind {'/'.join(kinds)}, got {err.kind!r}: {err.message}")
        return
    raise Mismatch(f"{type(err).__name__}: {err}")
