"""Kind ``vectors``: every test of one golden vector file, judged by the vectors package's own
judges (:func:`conformance.vectors.cases.judge_vectors`, the loop ``vectors verify --iut`` folds
too) against the file's expected result.

The vector directory is ``RunSettings.vectors`` (``--vectors DIR``), else the vectors shipped
with the harness (:mod:`conformance.vectors.location`; never a folder that happens to be in the
working directory). A catalogue file name with ``{profile}`` (``scaling_{profile}.json``) names
the file generated for the run's profile; such a file must carry that profile's TOML digest
(conformance.vectors.profile_info), else the run is refused as a usage error (exit 2), and its
requests name the profile as the run does (the ``--profile`` text). A vector file the directory
lacks makes the check ``skipped`` with ``missing`` set: the harness's own data is missing, so a
MUST check so skipped makes the run an installation error (exit 2), never CONFORMANT; the file of
a profile of the user's own (a TOML path) that the directory lacks is a plain skip with the
command that generates it (those vectors are the user's, not the harness's). A case's --case token is
``tcN``; a vector whose op the IUT does not list is counted as skipped, and so is one the IUT
answers ``unsupported`` where the protocol lets a shim refuse (an optional override, another
profile, an over-long sequence: :func:`conformance.shim.protocol.unsupported_allowed`); any other
``unsupported`` answer fails the vector. A file with nothing runnable makes the check ``skipped``.

Declared variants (``--accept``): a vector the IUT gets wrong, but whose answer equals the
answer of a variant the IUT declared, is *acceptable* (the check is then acceptable if nothing
failed). The variant's answer is the vector's own when the vector carries it (``IutCase.variants``:
the scaling vectors' ``rawByRounding``), else the reference codec's under that variant, as the
codec checks judge (e.g. the strict-saturation scaling vectors, which carry only the profile's
rounding), and then only where the variant changes the reference's answer.
"""

from __future__ import annotations

import json
from typing import Any

from conformance.checks.catalogue import CheckSpec
from conformance.checks.verdict import CaseFailure, CheckResult, Verdict, worse
from conformance.codec.scaling import builtin_profiles, load_profile
from conformance.iut import UNSENT, IutError, IutUnreachable
from conformance.shim.outcome import outcome_of
from conformance.shim.reference import ReferenceHandler, VariantHandler, parse_variant
from conformance.suite.kinds import Job
from conformance.suite.results import RunSettings, SuiteUsageError
from conformance.vectors.cases import BROKEN, MISMATCH, PASSED, SKIPPED, Mismatch, Skipped, judge_vectors, with_profile_arg
from conformance.vectors.kinds import BY_ALGORITHM, per_profile
from conformance.vectors.location import VectorDirError, VectorsMissing, vector_dir
from conformance.vectors.profile_info import mismatch

CHUNK = 512


def _profile_name(profile: str) -> str:
    """A profile's name (its ``name`` key when given as a file), for messages."""
    try:
        return load_profile(profile).name
    except (OSError, ValueError):
        return profile


def _tests_by_id(doc: dict[str, Any]) -> dict[int, dict[str, Any]]:
    return {t["tcId"]: t for g in doc.get("testGroups", []) for t in g.get("tests", []) if "tcId" in t}


def _reply_json(reply: Any) -> Any:
    if reply.error is None:
        return {"result": reply.result}
    err = reply.error
    if isinstance(err, IutError):
        return {"error": {"kind": err.kind, "message": err.message}}
    return {"failure": getattr(err, "verdict", "error"), "message": str(err)}


class VectorsKind:
    def __init__(self, job: Job) -> None:
        self.job = job

    def result(self, spec: CheckSpec) -> CheckResult:
        return run_vectors(spec, self.job.iut, self.job.ops, self.job.settings)


def run_vectors(spec: CheckSpec, iut: Any, ops: frozenset[str], settings: RunSettings) -> CheckResult:
    if spec.profile and settings.profile != spec.profile:
        why = (f"the vectors are for profile {spec.profile!r}; this run uses {_profile_name(settings.profile)!r} "
               "(give --vectors DIR holding vectors for that profile)")
        return CheckResult(spec.id, Verdict.SKIPPED, why, missing=why)
    profile = None
    name = spec.vectors
    if "{profile}" in name:
        from conformance.codec.scaling import ProfileError, load_profile
        try:
            profile = load_profile(settings.profile)
        except ProfileError as exc:
            raise SuiteUsageError(str(exc)) from None
        name = name.format(profile=profile.name)
    try:
        folder = vector_dir(settings.vectors)
    except VectorDirError as exc:
        raise SuiteUsageError(str(exc)) from None
    except VectorsMissing as exc:
        return CheckResult(spec.id, Verdict.SKIPPED, str(exc), missing=str(exc))
    path = folder / name
    if not path.is_file():
        hint = "give --vectors DIR"
        if profile is not None:
            hint = (f"generate them with: dex3-conformance vectors generate --profile {settings.profile} --out DIR, "
                    "then give --vectors DIR")
        why = f"no golden vector file {name} in {folder} ({hint})"
        if profile is not None and settings.profile not in builtin_profiles():
            # vectors for a profile of the user's own are the user's to generate, not the harness's data
            return CheckResult(spec.id, Verdict.SKIPPED, why)
        return CheckResult(spec.id, Verdict.SKIPPED, why, missing=why)
    doc = json.loads(path.read_text("utf-8"))
    kind = BY_ALGORITHM[doc["algorithm"]]
    cases = kind.iut_cases(doc)
    if profile is not None and per_profile(kind):
        why = mismatch(doc, profile, str(path))
        if why:
            raise SuiteUsageError(f"{spec.id}: refused: {why}")
        cases = with_profile_arg(cases, settings.profile)
    if settings.case is not None:
        cases = [c for c in cases if f"tc{c.tc_id}" == settings.case]
        if not cases:
            raise SuiteUsageError(f"{spec.id} has no case {settings.case!r} (cases are tcN, N a tcId of {name})")
    runnable = [c for c in cases if all(op in ops for op, _ in c.requests)]
    skipped = len(cases) - len(runnable)
    verdict, failed, failure = Verdict.PASSED, 0, None
    declared = _declared(settings.accepts)
    variant_handlers: dict[str, Any] = {}
    accepted: dict[str, int] = {}
    tests = _tests_by_id(doc)
    unsent = 0  # vectors charged crashed without being sent: the check's restart budget ran out
    for j in judge_vectors(iut, runnable, CHUNK):
        c, mine, broken = j.case, j.replies, j.broken
        if isinstance(broken, IutUnreachable):
            raise broken
        this, detail = Verdict.PASSED, ""
        if j.status == BROKEN:
            assert broken is not None
            this, detail = Verdict(broken.verdict), str(broken)
            unsent += UNSENT in detail
        elif j.status == SKIPPED:
            skipped += 1
            continue
        elif j.status == MISMATCH:
            variant = _accepted_variant(c, mine, declared, variant_handlers)
            if variant is not None:
                accepted[variant] = accepted.get(variant, 0) + 1
                verdict = worse(verdict, Verdict.ACCEPTABLE)
                continue
            this, detail = Verdict.FAILED, j.detail
        elif j.status != PASSED:  # a dodged 'unsupported'
            this, detail = Verdict.FAILED, j.detail
        if this.failing:
            failed += 1
            if failure is None or worse(verdict, this) is not verdict:
                token = f"tc{c.tc_id}"
                t = tests.get(c.tc_id, {})
                failure = CaseFailure(
                    case=token, op=c.requests[0][0], input=[{"op": op, "args": a} for op, a in c.requests],
                    expected={k: v for k, v in t.items() if k not in ("tcId",)},
                    got=[_reply_json(r) for r in mine], detail=f"{name} tcId {c.tc_id}: {detail}",
                    replay=settings.replay_command(spec.id, token),
                    last_request=getattr(broken, "last_request", None))
            verdict = worse(verdict, this)
    ran = len(runnable) - (skipped - (len(cases) - len(runnable)))
    if ran == 0:
        return CheckResult(spec.id, Verdict.SKIPPED, f"none of the {len(cases)} vectors of {name} could run "
                           f"(ops {', '.join(sorted({op for c in cases for op, _ in c.requests}))})")
    if failure is not None:
        msg = f"{failed} of {ran} vectors: {failure.detail}"
        if unsent:
            msg = (f"{failed} of {ran} vectors ({unsent} not sent: the IUT broke more often than the check's "
                   f"restart budget allows): {failure.detail}")
    else:
        msg = f"{ran} vectors of {name}"
        if skipped:
            msg += (f", {skipped} skipped (an op not listed in hello, or 'unsupported' to an optional override, "
                    "another profile or an over-long sequence)")
    if accepted:
        msg += "; " + ", ".join(f"{n} acceptable as declared ({v})" for v, n in sorted(accepted.items()))
    variant = ", ".join(sorted(accepted)) or None
    return CheckResult(spec.id, verdict, msg, ran, failed, failure, variant)


def _declared(accepts: Any) -> tuple[str, ...]:
    """The ``--accept`` values in the ``key=value`` spelling of ``IutCase.variants``."""
    return tuple("=".join(parse_variant(a)) for a in accepts or ())


def _accepted_variant(case: Any, replies: list[Any], declared: tuple[str, ...], handlers: dict[str, Any]) -> str | None:
    """The first declared variant whose answer the replies match (see the module doc)."""
    for name in declared:
        judge = case.variants.get(name)
        if judge is not None:
            try:
                judge(replies)
            except (Mismatch, Skipped):
                continue
            return name
        if name not in handlers:
            handlers[name] = VariantHandler(*parse_variant(name))
        if _is_variant_answer(case.requests, replies, handlers[name]):
            return name
    return None


def _is_variant_answer(requests: list[tuple[str, dict[str, Any]]], replies: list[Any], variant: Any) -> bool:
    """Every reply is the variant reference's answer (same result, or same error kind), and the
    variant answers at least one request differently from the reference."""
    from conformance.shim.outcome import reference_outcome
    reference, differs = ReferenceHandler(), False
    for (op, args), reply in zip(requests, replies, strict=True):
        want, got = reference_outcome(variant, op, args), outcome_of(reply)
        if (want.result, want.error_kind) != (got.result, got.error_kind):
            return False
        ref = reference_outcome(reference, op, args)
        differs = differs or (ref.result, ref.error_kind) != (want.result, want.error_kind)
    return differs
