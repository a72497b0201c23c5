"""docs/protocol.md: every clause a check cites exists, and the ambiguities are numbered and kept."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "protocol.md").read_text("utf-8")
ANCHORS = re.findall(r'<a id="(P-[A-Z]+-\d+)"></a>', DOC)


def test_anchors_are_unique():
    assert len(ANCHORS) == len(set(ANCHORS)) and len(ANCHORS) > 30


def test_every_clause_a_check_cites_is_in_the_doc():
    catalogue = tomllib.loads((ROOT / "conformance" / "data" / "checks.toml").read_text("utf-8"))
    cited = {c["clause"] for c in catalogue["check"]}
    assert cited - set(ANCHORS) == set()


def test_every_clause_cited_anywhere_in_the_code_or_docs_exists():
    cited = set()
    for path in [*ROOT.glob("conformance/**/*.py"), *ROOT.glob("docs/*.md"), *ROOT.glob("tests/*.py")]:
        if path.name != "test_protocol_doc.py":
            cited |= set(re.findall(r"\bP-[A-Z]+-\d+\b", path.read_text("utf-8")))
    assert cited - set(ANCHORS) == set()


def test_ambiguities_are_numbered_in_order():
    numbers = [int(n) for n in re.findall(r"^\*\*A(\d+)\. ", DOC, flags=re.M)]
    assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) >= 20


def test_the_ambiguities_the_issue_names_are_each_discussed():
    section = DOC[DOC.index("## Ambiguities"):]
    for topic in ["side of the scale factors", "100rad/s", "Status 6", "stopMotors", "pressure field",
                  "CRC coverage", "Rounding and saturation", "Two state topic names", "0.742 vs -0.724",
                  "timeout bit in Unitree's demos"]:
        assert topic in section, topic
