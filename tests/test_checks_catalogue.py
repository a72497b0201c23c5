"""The check catalogue: data, selection, and the generated docs/checks.md."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import pytest

from conformance.checks.catalogue import (
    CATALOGUE,
    ROLES,
    CatalogueError,
    get,
    keyword_matcher,
    select,
)
from conformance.checks.docs import render
from conformance.checks.registry import registered_ids

ROOT = Path(__file__).resolve().parents[1]


def test_every_catalogue_entry_has_exactly_one_implementation() -> None:
    assert {c.id for c in CATALOGUE} == registered_ids()


def test_ids_are_unique_and_name_their_area() -> None:
    ids = [c.id for c in CATALOGUE]
    assert len(ids) == len(set(ids))
    assert all(c.id.startswith(c.area + "-") for c in CATALOGUE)


def test_every_role_has_checks_and_every_check_a_clause() -> None:
    assert {c.role for c in CATALOGUE} == set(ROLES)
    assert all(c.clause.startswith("P-") for c in CATALOGUE)


def test_observation_checks_name_a_plan_and_codec_checks_ops() -> None:
    for c in CATALOGUE:
        if c.kind == "observation":
            assert c.observation in ("controller", "hand", "hand-timeout", "bridge"), c.id
        else:
            assert c.ops and not c.observation, c.id


def test_keyword_expressions_select_like_pytest() -> None:
    ids = [c.id for c in select(keyword="MODE and not MODE-004")]
    assert ids == ["MODE-001", "MODE-002", "MODE-003", "VEC-001"]  # VEC-001 needs mode.pack
    assert [c.id for c in select(keyword="crc32 and property")] == ["CRC-002"]
    assert all(c.role == "hand" for c in select(roles=["hand"]))
    assert keyword_matcher("(frame or scale) and SHOULD")(get("FRAME-007"))


@pytest.mark.parametrize("bad", ["MODE and", "(", "not"])
def test_malformed_keyword_is_a_usage_error(bad: str) -> None:
    with pytest.raises(CatalogueError):
        select(keyword=bad)


def test_unknown_check_and_role_are_usage_errors() -> None:
    with pytest.raises(CatalogueError):
        get("NOPE-001")
    with pytest.raises(CatalogueError):
        select(roles=["driver"])


def test_docs_checks_md_is_generated_from_the_catalogue() -> None:
    want = render(ROOT / "fixtures" / "mutants" / "mutants.toml")
    have = (ROOT / "docs" / "checks.md").read_text("utf-8")
    assert have == want, "docs/checks.md is stale: run `python -m conformance.checks.docs`"
    for c in CATALOGUE:
        assert f"| {c.id} |" in have
    # The score is computed from the recorded run (fixtures/mutants/results.json), not counted from
    # the declarations: a mutant whose recorded run passed a declared check is not "killed".
    table = tomllib.loads((ROOT / "fixtures" / "mutants" / "mutants.toml").read_text("utf-8"))
    runs = json.loads((ROOT / "fixtures" / "mutants" / "results.json").read_text("utf-8"))["runs"]
    mutants = table["mutant"] + table["dds_mutant"]
    failing = {"failed", "type-mismatch", "protocol-error", "timeout", "crashed"}
    killed = [m for m in mutants if m["id"] in runs and runs[m["id"]]["problems"] == []
              and all(runs[m["id"]]["verdicts"].get(c) in failing for c in m["killed_by"])]
    checks = {c for m in mutants if m["id"] in runs for c in m["killed_by"]
              if runs[m["id"]]["verdicts"].get(c) in failing}
    assert len(mutants) >= 25
    assert (f"Mutation score: {len(killed)}/{len(mutants)} mutants failed every check they declare, saying the "
            "declared diagnosis; "
            f"{len(checks)}/{len(CATALOGUE)} checks killed by a mutant that declares them.") in have
    for c in CATALOGUE:  # the per-check table names a killer for every check, or says none
        assert re.search(rf"^\| {c.id} \| (`\w+`(, )?)+ \|$|^\| {c.id} \| \*\*none\*\* \|$", have, re.M), c.id
