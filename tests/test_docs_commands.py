"""The docs tested as code: every fenced block of README.md and docs/*.md (tests/docs_blocks.py).

Why a runner of our own and not pytest-examples or cram files: pytest-examples checks Python
blocks only, and cram wants the commands copied into .t files, which drift from the Markdown; the
docs' commands are shell lines in the Markdown itself, so this reads those very blocks (a block
added later is picked up), with directives in HTML comments for what is not a runnable command.

How a block is run, as a new user following the text literally would:

- in a scratch folder that looks like a fresh checkout after ``./bootstrap.sh`` (each top-level
  entry of the repository linked in, ``.venv`` included), so what a command writes (reports,
  findings, promoted vectors) lands there, never in the checkout;
- README's and examples/README.md's commands with the virtual environment *not* activated (they
  spell ``.venv/bin/``);
  docs/*.md commands with it activated, as README says (``. .venv/bin/activate``);
- the docs' placeholders resolve to what ships (:data:`PLACEHOLDERS`), and fuzz budgets are cut
  to :data:`BUDGET` (said in each command as run);
- the same command in two blocks runs once (the second reuses the outcome).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.docs_blocks import Block, Command, commands, output_matches, parse_blocks

ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
DOCS = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")), "examples/README.md"]
BLOCKS = [b for d in DOCS for b in parse_blocks(d, (ROOT / d).read_text("utf-8"))]
BUDGET = "5s"
TIMEOUT_S = 180

#: Placeholder -> what it resolves to in the scratch folder (a link to a shipped file).
PLACEHOLDERS = {
    "my_codec_shim": "examples/python/codec_shim.py",
    "my_shim": "examples/python/codec_shim.py",
    "my_pkg/__init__.py": "examples/python/__init__.py",
    "my_pkg/shim.py": "examples/python/codec_shim.py",
    "mypkg/__init__.py": "examples/python/__init__.py",
    "mypkg/codec.py": "examples/python/codec_shim.py",
    "my_driver": "examples/python/driver.py",
    # No example bridge ships (the reference bridge is `dex3-conformance bridge`): a wrapper that
    # runs it with the documented placeholders, written by the fixture.
    "my_bridge": None,
}
#: The finding id the docs write as ID: a finding made by fuzzing a mutant with one known bug
#: (the shipped examples are correct, so fuzzing them finds nothing to replay or promote).
#: Options whose --help shows another spelling of the same option.
HELP_ALIASES = {"--junitxml": "--junit-xml"}
ID_MUTANT = "python:fixtures.mutants.codec_zlib_crc:Handler"

_BRIDGE_WRAPPER = """#!/bin/sh
# my_bridge --port TTY [--cyclone CONFIG]: the reference bridge on the domain of $CYCLONEDDS_URI
while [ $# -gt 0 ]; do case "$1" in --port) tty=$2; shift 2;; --cyclone) shift 2;; *) shift;; esac; done
domain=$(sed -n 's/.*Domain Id="\\([0-9]*\\)".*/\\1/p' "${CYCLONEDDS_URI#file://}")
exec dex3-conformance bridge --domain "$domain" --tty "$tty"
"""


def _env(activated: bool) -> dict[str, str]:
    path = [d for d in os.environ.get("PATH", "").split(os.pathsep) if d and Path(d) != VENV_BIN]
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "CYCLONEDDS_URI")}
    env.update(NO_COLOR="1", PATH=os.pathsep.join(([str(VENV_BIN)] if activated else []) + path))
    if activated:
        env["VIRTUAL_ENV"] = str(VENV_BIN.parent)
    return env


@pytest.fixture(scope="module")
def user_dir(tmp_path_factory):
    work = tmp_path_factory.mktemp("fresh-checkout")
    for entry in ROOT.iterdir():
        if entry.name not in (".git", ".pytest_cache", ".hypothesis", ".dex3-findings", "reports"):
            (work / entry.name).symlink_to(entry)
    for name, target in PLACEHOLDERS.items():
        dest = work / name
        dest.parent.mkdir(exist_ok=True)
        if target is None:
            dest.write_text(_BRIDGE_WRAPPER)
            dest.chmod(0o755)
        else:
            dest.symlink_to(ROOT / target)
    # docs/scaling.md's my-rotor.toml: "a copy of dex3.toml with" the keys its toml block shows.
    rotor = (ROOT / "conformance/data/profiles/dex3.toml").read_text("utf-8")
    (block,) = [b for b in BLOCKS if b.path == "docs/scaling.md" and b.lang == "toml" and "my-rotor.toml" in b.body]
    for key, value in re.findall(r"(?m)^(\w+) = (.*)$", block.body):
        rotor, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", rotor)
        assert n == 1, f"docs/scaling.md sets {key}, which dex3.toml does not have"
    (work / "my-rotor.toml").write_text(rotor, "utf-8")
    r = subprocess.run([str(VENV_BIN / "dex3-conformance"), "fuzz", "--iut", ID_MUTANT, "--cases", "500", "--mode", "ci",
                        "--seed", "1", "--json"], cwd=work, env=_env(False), capture_output=True, text=True,
                       timeout=TIMEOUT_S, check=False)
    assert r.returncode == 1, r.stderr[-2000:]
    import json

    finding = json.loads(r.stdout.strip().splitlines()[-1])["findings"][0]["id"]
    return {"dir": work, "ID": finding, "cache": {}}


def _as_run(block: Block, cmd: Command, user: dict) -> str:
    text = re.sub(r"--budget \S+", f"--budget {BUDGET}", cmd.text)
    return re.sub(r"(?<![\w-])ID(?![\w-])", user["ID"], text)


def _matching(block: Block, kind: str, cmd: Command) -> list[dict[str, str]]:
    return [d.attrs for d in block.directive(kind) if "line" not in d.attrs or d.attrs["line"] in cmd.text]


def _run(block: Block, cmd: Command, user: dict) -> tuple[int, str, str]:
    """(exit status, output, the command as run)."""
    text = _as_run(block, cmd, user)
    key = re.sub(r"(^|\s)\.venv/bin/", r"\1", text)
    if key in user["cache"]:
        return (*user["cache"][key], text)
    env = _env(activated=block.path.startswith("docs/"))
    if _matching(block, "background", cmd):
        p = subprocess.Popen(["bash", "-c", f"exec {text}"], cwd=user["dir"], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            first = p.stdout.readline()  # bounded: the command dies or prints within TIMEOUT_S (timer below)
        finally:
            os.killpg(p.pid, signal.SIGTERM)
            try:
                rest, _ = p.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                rest, _ = p.communicate()
        out, rc = first + rest, p.returncode
        if not first:
            rc = -1
    else:
        try:
            p = subprocess.run(["bash", "-c", text], cwd=user["dir"], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, timeout=TIMEOUT_S, check=False)
            rc, out = p.returncode, p.stdout
        except subprocess.TimeoutExpired as exc:
            rc, out = -1, f"(timed out after {TIMEOUT_S} s) {exc.output or ''}"
    user["cache"][key] = (rc, out)
    return rc, out, text


def _help_options(program: list[str], user: dict) -> str:
    p = subprocess.run([*program, "--help"], cwd=user["dir"], env=_env(True), capture_output=True, text=True,
                       timeout=60, check=False)
    return p.stdout + p.stderr


@pytest.mark.parametrize("block", BLOCKS, ids=[b.name for b in BLOCKS])
def test_doc_block(block: Block, user_dir, record_property):
    kind = block.kind
    record_property("kind", kind)
    if kind in ("text", "other"):
        pytest.skip(f"not a command ({block.lang or 'text'}" + (f": {block.directive('text')[0].attrs['reason']}"
                                                                if block.directive("text") and "reason" in
                                                                block.directive("text")[0].attrs else "") + ")")
    if kind == "python":
        p = subprocess.run([sys.executable, "-"], input=block.body, cwd=user_dir["dir"], env=_env(True), text=True,
                           capture_output=True, timeout=TIMEOUT_S, check=False)
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        return
    if kind == "synopsis":
        _check_synopsis(block, user_dir)
        return
    wrapped = False
    if kind == "output":
        attrs = block.directive("output")[0].attrs
        cmd = Command(block.line, attrs["cmd"], expected=block.body.split("\n"), exit=int(attrs.get("exit", "0")))
        cmds, wrapped = [cmd], attrs.get("wrapped") == "yes"
    else:
        cmds = commands(block)
        assert cmds, f"{block.name}: a shell block without a command (mark it <!-- docs-test: text -->)"
    ran, skipped = [], []
    for cmd in cmds:
        why = _matching(block, "hardware", cmd) or _matching(block, "skip", cmd)
        if why:
            skipped.append(f"line {cmd.line}: {why[0].get('reason', 'skipped')}")
            continue
        want = int(_matching(block, "exit", cmd)[0]["code"]) if _matching(block, "exit", cmd) else cmd.exit
        rc, out, text = _run(block, cmd, user_dir)
        shown = f"{block.name} line {cmd.line}: $ {text}\n{out[-4000:]}"
        assert rc == want, f"exit {rc}, the docs say {want}\n{shown}"
        if cmd.expected is not None:
            expected, got = cmd.expected, out.split("\n")
            if wrapped:  # the docs broke long lines: compare the words, every one of them
                expected, got = [" ".join(" ".join(expected).split())], [" ".join(out.split())]
            assert output_matches(expected, got), \
                "output differs from the docs\n--- docs\n" + "\n".join(cmd.expected) + f"\n--- got\n{shown}"
        ran.append(text)
    record_property("ran", " ;; ".join(ran))
    if skipped and not ran:
        pytest.skip("; ".join(skipped))
    if skipped:
        record_property("skipped", "; ".join(skipped))


def _check_synopsis(block: Block, user: dict) -> None:
    """Each synopsis line names a program and verb; every --option it shows must be in its --help."""
    helps: dict[str, str] = {}
    current: list[str] | None = None
    for row in block.body.split("\n"):
        words = row.split()
        if not words:
            continue
        if words[0] in ("dex3-conformance", "pytest", "dds_peer"):
            prog = {"dex3-conformance": [str(VENV_BIN / "dex3-conformance")], "pytest": [str(VENV_BIN / "pytest"),
                    "-p", "no:cacheprovider"], "dds_peer": [str(ROOT / "fixtures/c/build/dds_peer")]}[words[0]]
            verb = [w for w in words[1:5] if re.fullmatch(r"[a-z][a-z-]*", w)]
            if words[0] == "dex3-conformance":
                verb = verb[:2] if verb[:2] in (["fuzz", "replay"], ["fuzz", "list"], ["vectors", "verify"],
                                                ["vectors", "promote"], ["vectors", "generate"],
                                                ["vectors", "history"]) else verb[:1]
            else:
                verb = []
            current = prog + verb
        if current is None:
            continue
        key = " ".join(current)
        if key not in helps:
            helps[key] = _help_options(current, user)
        for opt in re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", row):
            opt = HELP_ALIASES.get(opt, opt)
            assert re.search(rf"{opt}(?![\w-])", helps[key]) or (current[-1] == "replay" and opt == "--findings"), \
                f"{block.name}: {key} --help does not list {opt}"


def test_every_block_is_classified():
    """A directive must name a known kind (a typo would silently change what is run)."""
    known = {"text": {"reason"}, "synopsis": set(), "output": {"cmd", "exit", "wrapped"}, "hardware": {"line", "reason"},
             "skip": {"line", "reason"}, "exit": {"line", "code"}, "background": {"line"}}
    bad = [(b.name, d.kind, sorted(d.attrs)) for b in BLOCKS for d in b.directives
           if d.kind not in known or set(d.attrs) - known[d.kind]]
    assert not bad, bad
    for b in BLOCKS:  # a line= that matches no command of its block is a stale directive
        for d in b.directives:
            if "line" in d.attrs:
                assert any(d.attrs["line"] in c.text for c in commands(b)), (b.name, d)
    assert len(BLOCKS) > 30  # the runner found the docs' blocks


def test_output_matching_is_exact_but_for_the_declared_tokens():
    assert output_matches(["0xc704dd7b"], ["0xc704dd7b", ""])
    assert not output_matches(["0xc704dd7b"], ["0xc704dd7c"])
    assert output_matches(["42 checks: 42 passed in <seconds> s", "..."], ["42 checks: 42 passed in 3.2 s", "a", "b"])
    assert not output_matches(["42 checks: 42 passed in <seconds> s"], ["42 checks: 41 passed in 3.2 s"])
    assert not output_matches(["a"], ["a", "b"])  # an extra line is a difference


def test_a_block_whose_command_fails_fails(tmp_path):
    """The runner can fail: a shell block with a command that exits non-zero."""
    (b,) = parse_blocks("x.md", "```sh\nfalse   # fails\n```\n")
    (c,) = commands(b)
    assert c.text == "false"
    user = {"dir": tmp_path, "ID": "x", "cache": {}}
    assert _run(b, c, user)[0] == 1
    (b2,) = parse_blocks("x.md", '<!-- docs-test: exit line="false" code="1" -->\n```\nfalse\ntrue\n```\n')
    assert [d.kind for d in b2.directives] == ["exit"] and _matching(b2, "exit", commands(b2)[0])



def test_a_synopsis_option_the_program_lacks_fails(tmp_path):
    (b,) = parse_blocks("x.md", "<!-- docs-test: synopsis -->\n```\ndex3-conformance bridge --domain N [--no-such-option]\n```\n")
    with pytest.raises(AssertionError, match="does not list --no-such-option"):
        _check_synopsis(b, {"dir": tmp_path})
    (ok,) = parse_blocks("x.md", "<!-- docs-test: synopsis -->\n```\ndex3-conformance bridge --domain N [--duration S]\n```\n")
    _check_synopsis(ok, {"dir": tmp_path})


def test_a_console_block_is_held_to_its_output(tmp_path):
    text = "```console\n$ echo 0xc704dd7b\n0xc704dd7b\n$ echo took 3.25 s; exit 3\ntook <seconds> s\n[3]\n```\n"
    (b,) = parse_blocks("x.md", text)
    one, two = commands(b)
    assert (one.text, one.expected, one.exit) == ("echo 0xc704dd7b", ["0xc704dd7b"], 0)
    assert (two.expected, two.exit) == (["took <seconds> s"], 3)
    user = {"dir": tmp_path, "ID": "x", "cache": {}}
    rc, out, _ = _run(b, two, user)
    assert rc == 3 and output_matches(two.expected, out.split("\n"))
    rc, out, _ = _run(b, Command(1, "echo 0xc704dd7c"), user)
    assert not output_matches(one.expected, out.split("\n"))
