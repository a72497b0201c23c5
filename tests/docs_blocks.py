"""The fenced code blocks of README.md and docs/*.md, read as the docs test runs them (pure: no I/O
but reading the Markdown text it is given).

Every fenced block is one of:

- a **shell block** (info string empty, ``sh``, ``bash`` or ``shell``): every line is a command,
  run as printed (a trailing ``# comment`` is text for the reader; a line that is only a comment
  is skipped; a line ending in ``\\`` continues on the next);
- a **console block** (``console``): ``$ COMMAND`` lines, each followed by the output the docs
  promise (matched, see :func:`output_matches`) and optionally ``[N]``, the exit status (else 0);
- anything else (``python``, ``json``, ``toml``, ``c``, ``rust``, ...): not a shell command.
  ``python`` blocks are run as scripts from the checkout (a library example).

A block is told apart from a command by a directive in an HTML comment (invisible when the
Markdown is rendered) on the lines just above its fence, several allowed:

    <!-- docs-test: text -->                         a grammar, diagram or layout, not a command
    <!-- docs-test: synopsis -->                     usage lines: each --option shown must be in
                                                     the verb's --help
    <!-- docs-test: output cmd="..." exit="2" -->    the block is what that command prints
                                                     (wrapped="yes": lines the docs broke; the
                                                     words are compared, all of them)
    <!-- docs-test: hardware reason="..." -->        needs a robot or a real device: skipped, with
                                                     the reason (line="TEXT": only the command
                                                     lines containing TEXT)
    <!-- docs-test: skip reason="..." -->            not run, with the reason (line="TEXT" too)
    <!-- docs-test: exit line="TEXT" code="1" -->    the command containing TEXT exits with code
    <!-- docs-test: background line="TEXT" -->       runs until stopped: start it, wait for its
                                                     first output line, stop it with SIGTERM

A shell block without a directive is run, so a block added later is picked up (and fails until it
works or says what it is).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

SHELL_LANGS = {"", "sh", "bash", "shell"}
_FENCE = re.compile(r"^(\s*)(`{3,})\s*([\w+-]*)(?:\s+[^`\s][^`]*)?\s*$")  # the language, then any words
_DIRECTIVE = re.compile(r"^\s*<!--\s*docs-test:\s*(\w[\w-]*)(.*?)-->\s*$")
_ATTR = re.compile(r'(\w[\w-]*)="((?:[^"\\]|\\.)*)"')

#: Named tokens an expected output may use where the output legitimately varies. Nothing else in
#: an expected line is tolerant except ``...`` (any text inside a line; a line of its own: any
#: number of lines).
TOKENS = {
    "<seconds>": r"\d+(?:\.\d+)?",   # a duration (a run's time, a rate)
    "<n>": r"\d+",                   # a count that depends on the run (cases, examples)
    "<domain>": r"\d+",              # a DDS domain id the harness picked
    "<path>": r"\S+",                # a file path on this machine
    "<hex>": r"[0-9a-f]+",           # an id made from a hash (finding ids)
}


@dataclass(frozen=True)
class Directive:
    kind: str
    attrs: dict[str, str]


@dataclass
class Command:
    line: int                  # 1-based line in the Markdown file
    text: str                  # the command as printed (comment removed)
    expected: list[str] | None = None   # console blocks: the promised output lines
    exit: int = 0


@dataclass
class Block:
    path: str
    line: int                  # 1-based line of the opening fence
    lang: str
    body: str
    directives: list[Directive] = field(default_factory=list)

    @property
    def name(self) -> str:
        return f"{self.path}:{self.line}"

    def directive(self, kind: str) -> list[Directive]:
        return [d for d in self.directives if d.kind == kind]

    @property
    def kind(self) -> str:
        """shell, console, python, synopsis, output, text, or other."""
        for k in ("text", "synopsis", "output"):
            if self.directive(k):
                return k
        if self.lang in SHELL_LANGS:
            return "shell"
        if self.lang in ("console", "python"):
            return self.lang
        return "other"


def parse_blocks(path: str, text: str) -> list[Block]:
    """Every fenced block of one Markdown file, with the directives just above it."""
    lines = text.split("\n")
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang, start = m.group(2), m.group(3), i
        j = i + 1
        while j < len(lines) and not re.match(rf"^\s*{fence}\s*$", lines[j]):
            j += 1
        if j == len(lines):
            raise ValueError(f"{path}:{start + 1}: code block never closed")
        directives, k = [], start - 1
        while k >= 0 and (lines[k].strip() == "" or _DIRECTIVE.match(lines[k])):
            d = _DIRECTIVE.match(lines[k])
            if d:
                directives.insert(0, Directive(d.group(1), {a: v.replace('\\"', '"')
                                                            for a, v in _ATTR.findall(d.group(2))}))
            elif directives or k < start - 1:
                break  # one blank line between directive and fence at most
            k -= 1
        indent = len(m.group(1))
        body = "\n".join(line[indent:] for line in lines[start + 1:j])
        blocks.append(Block(path, start + 1, lang, body, directives))
        i = j + 1
    return blocks


def _strip_comment(line: str) -> str:
    """The command of a shell line without its trailing ``# comment``: the first ``#`` that starts a
    word outside quotes."""
    quote = None
    for n, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (n == 0 or line[n - 1].isspace()):
            return line[:n].rstrip()
    return line.rstrip()


def commands(block: Block) -> list[Command]:
    """The commands of a shell or console block, in order."""
    out: list[Command] = []
    rows = block.body.split("\n")
    if block.kind == "console":
        for n, row in enumerate(rows):
            if row.startswith("$ "):
                out.append(Command(block.line + 1 + n, row[2:].strip(), expected=[]))
            elif out:
                m = re.fullmatch(r"\[(\d+)\]", row.strip())
                if m:
                    out[-1].exit = int(m.group(1))
                else:
                    assert out[-1].expected is not None
                    out[-1].expected.append(row.rstrip())
        for c in out:
            while c.expected and c.expected[-1] == "":
                c.expected.pop()
        return out
    pending, first = "", 0
    for n, row in enumerate(rows):
        text = _strip_comment(row) if not pending else row.rstrip()
        if not pending and not text:
            continue
        if text.endswith("\\"):
            pending, first = pending + text[:-1] + " ", first or block.line + 1 + n
            continue
        out.append(Command(first or block.line + 1 + n, (pending + text).strip()))
        pending, first = "", 0
    return out


def _line_regex(expected: str) -> re.Pattern[str]:
    parts = re.split(r"(\.\.\.|" + "|".join(re.escape(t) for t in TOKENS) + ")", expected)
    rx = "".join(".*" if p == "..." else TOKENS[p] if p in TOKENS else re.escape(p) for p in parts)
    return re.compile(rx)


def output_matches(expected: list[str], actual: list[str]) -> bool:
    """Whether ``actual`` lines (trailing blanks stripped) are what ``expected`` promises: line for
    line, exactly, except ``...`` and the :data:`TOKENS`."""
    actual = [a.rstrip() for a in actual]
    while actual and actual[-1] == "":
        actual.pop()

    def match(i: int, j: int) -> bool:
        if i == len(expected):
            return j == len(actual)
        if expected[i] == "...":
            return any(match(i + 1, k) for k in range(j, len(actual) + 1))
        return j < len(actual) and _line_regex(expected[i]).fullmatch(actual[j]) is not None and match(i + 1, j + 1)

    return match(0, 0)
