"""The check catalogue, read once from ``conformance/data/checks.toml``. Pure, no I/O beyond that.

Callers may rely on: :data:`CATALOGUE` is in file order, ids are unique and stable, every entry's
``role``, ``level`` and ``kind`` is one of the documented values, and :func:`select` never
reorders the catalogue.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from conformance.data.checks_toml import CHECKS_TOML
from conformance.data.checks_toml import PARAMS as PARAMS  # the catalogue's [params], read there once
from conformance.errors import UserError

ROLES = ("codec", "bridge", "controller", "hand")
LEVELS = ("MUST", "SHOULD")
KINDS = ("cases", "property", "vectors", "observation")
PLOTS = ("joints", "commands", "rate", "pressure", "timeout", "bridge")  # conformance.report.plots draws each
_ID = re.compile(r"[A-Z]+-\d{3}")


class CatalogueError(UserError):
    """The catalogue file, or a selection over it, is wrong (a configuration error)."""


@dataclass(frozen=True)
class CheckSpec:
    """One catalogue entry: what is checked, where the rule comes from, what it needs."""

    id: str
    title: str
    area: str
    role: str
    clause: str
    level: str
    needs: tuple[str, ...]
    kind: str
    seed: str = ""
    vectors: str = ""  # kind "vectors": the file name in the vector directory
    profile: str = ""  # the only profile the check applies to ("" = any)
    plot: str = ""  # kind "observation": the picture the HTML report draws for it (conformance.report.plots)

    @property
    def ops(self) -> tuple[str, ...]:
        """The shim ops this check sends (needs that are not observations)."""
        return tuple(n for n in self.needs if not n.startswith("observe:"))

    @property
    def observation(self) -> str | None:
        """The observation plan this check reads (``controller``, ``hand``...), if any."""
        for n in self.needs:
            if n.startswith("observe:"):
                return n.split(":", 1)[1]
        return None

    def keywords(self) -> set[str]:
        """Words ``-k`` matches against (case-insensitively, as substrings); not the title, whose
        prose would make short words match far too much."""
        return {self.id, self.area, self.role, self.level, self.kind, self.clause, *self.needs}


def _load() -> tuple[CheckSpec, ...]:
    data = CHECKS_TOML
    out: list[CheckSpec] = []
    for entry in data.get("check", []):
        spec = CheckSpec(
            id=entry["id"], title=entry["title"], area=entry["area"], role=entry["role"],
            clause=entry["clause"], level=entry["level"], needs=tuple(entry.get("needs", ())),
            kind=entry["kind"], seed=entry.get("seed", ""), vectors=entry.get("vectors", ""),
            profile=entry.get("profile", ""), plot=entry.get("plot", ""),
        )
        if (spec.kind == "vectors") != bool(spec.vectors):
            raise CatalogueError(f"{spec.id}: vector checks, and only they, name a vectors file")
        if not _ID.fullmatch(spec.id) or not spec.id.startswith(spec.area + "-"):
            raise CatalogueError(f"check id {spec.id!r} must be AREA-NNN with area {spec.area!r}")
        if spec.role not in ROLES or spec.level not in LEVELS or spec.kind not in KINDS:
            raise CatalogueError(f"{spec.id}: bad role/level/kind {spec.role}/{spec.level}/{spec.kind}")
        if (spec.kind == "observation") != (spec.observation is not None):
            raise CatalogueError(f"{spec.id}: observation checks, and only they, need observe:PLAN")
        if spec.plot and (spec.kind != "observation" or spec.plot not in PLOTS):
            raise CatalogueError(f"{spec.id}: plot {spec.plot!r}: only observation checks draw one, of {PLOTS}")
        out.append(spec)
    ids = [c.id for c in out]
    dup = {i for i in ids if ids.count(i) > 1}
    if dup:
        raise CatalogueError(f"duplicate check ids: {sorted(dup)}")
    return tuple(out)


CATALOGUE = _load()  # PARAMS: checks.toml [params], from conformance.data.checks_toml
_BY_ID = {c.id: c for c in CATALOGUE}


def get(check_id: str) -> CheckSpec:
    try:
        return _BY_ID[check_id.upper()]
    except KeyError:
        raise CatalogueError(f"no check {check_id!r}; see `dex3-conformance checks`") from None


# -- -k expressions -------------------------------------------------------------------------------
_TOKEN = re.compile(r"\(|\)|[^\s()]+")


def keyword_matcher(expr: str) -> Any:
    """A predicate over CheckSpec for a pytest-style ``-k`` expression.

    Words match case-insensitively as substrings of any keyword (id, area, role, level, kind,
    clause, needs); ``and``, ``or``, ``not`` and parentheses combine them. Raises
    :class:`CatalogueError` for a malformed expression."""
    tokens = _TOKEN.findall(expr)
    if not tokens:
        raise CatalogueError("empty -k expression")

    def compile_with(spec: CheckSpec) -> str:
        words = [w.lower() for w in spec.keywords()]
        parts = []
        for t in tokens:
            if t in ("and", "or", "not", "(", ")"):
                parts.append(t)
            else:
                low = t.lower()
                parts.append("True" if any(low in w for w in words) else "False")
        return " ".join(parts)

    probe = compile_with(CATALOGUE[0])
    try:
        eval(probe, {"__builtins__": {}}, {})  # only True/False/and/or/not/parens can be here
    except SyntaxError:
        raise CatalogueError(f"malformed -k expression {expr!r}") from None
    return lambda spec: bool(eval(compile_with(spec), {"__builtins__": {}}, {}))


def select(*, ids: Iterable[str] = (), keyword: str | None = None, roles: Iterable[str] = (),
           catalogue: Iterable[CheckSpec] = CATALOGUE) -> list[CheckSpec]:
    """Checks in catalogue order, restricted to ``ids`` (exact), ``roles`` and a ``-k`` expression."""
    want_ids = {get(i).id for i in ids}
    want_roles = set(roles)
    bad = want_roles - set(ROLES)
    if bad:
        raise CatalogueError(f"unknown role(s) {sorted(bad)}; roles are {', '.join(ROLES)}")
    match = keyword_matcher(keyword) if keyword else None
    out = []
    for c in catalogue:
        if want_ids and c.id not in want_ids:
            continue
        if want_roles and c.role not in want_roles:
            continue
        if match and not match(c):
            continue
        out.append(c)
    return out
