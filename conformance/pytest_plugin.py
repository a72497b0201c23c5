"""pytest plugin (entry point ``pytest11``): ``pytest --dex3-iut SPEC`` turns the catalogue into
test items, one per check, so ``--junitxml``, ``-k``, ``-x`` and xdist work as usual. The items
are the checks ``dex3-conformance run`` would select: without ``--dex3-role``, those the IUT's
adapter can reach (so the IUT is opened at collection); with it, every check of those roles.

Items are named ``dex3::CHECK-ID`` (node id ``dex3-conformance::CHECK-ID``) and carry the
markers ``dex3_<role>`` and ``dex3_<level>``. A failing verdict fails the item with the check's
report (input, expected, got, replay command); ``skipped`` skips it with the reason, except
a MUST check skipped for want of the harness's own data (no golden vector file: an incomplete
installation), which fails; ``inconclusive`` (the harness too busy to judge a timing) skips
with ``inconclusive: `` and the figures; ``acceptable`` passes. Without ``--dex3-iut`` the plugin
adds nothing. Each pytest process
(each xdist worker) opens the IUT once, on first use, and closes it at the end of the session.
"""

from __future__ import annotations

from typing import Any

import pytest

_STATE: dict[str, Any] = {}
# ``pytest --dex3-fuzz TARGET ...``: fuzz campaign shards as items (conformance/fuzz/pytest_fuzz.py).
pytest_plugins = ["conformance.fuzz.pytest_fuzz"]


def pytest_addoption(parser: pytest.Parser) -> None:
    g = parser.getgroup("dex3", "Dex3-1 conformance suite")
    g.addoption("--dex3-iut", default=None, metavar="SPEC", help="run the conformance checks against this IUT")
    g.addoption("--dex3-profile", default=None, help="scaling profile name or TOML path (default dex3)")
    g.addoption("--dex3-side", default=None, choices=["left", "right"],
                help="hand side (default: the dds: spec's side=, else left)")
    g.addoption("--dex3-accept", action="append", default=[], metavar="VARIANT")
    g.addoption("--dex3-role", action="append", default=[], help="only checks of this role (repeatable)")
    g.addoption("--dex3-max-examples", type=int, default=None)
    g.addoption("--dex3-iut-opt", action="append", default=[], metavar="KEY=VALUE")
    g.addoption("--dex3-no-sandbox", action="store_true", default=False,
                help="launch IUT programs on this machine's own network (default: a private network namespace)")
    g.addoption("--dex3-vectors", default=None, metavar="DIR",
                help="golden vector directory (default: the vectors shipped with the harness)")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "dex3_codec: Dex3 conformance check of the codec role")
    for name in ("bridge", "controller", "hand", "MUST", "SHOULD"):
        config.addinivalue_line("markers", f"dex3_{name}: Dex3 conformance check ({name})")


class Dex3Failure(Exception):
    """A failing verdict; its text is the check's report."""


class CheckItem(pytest.Item):
    def __init__(self, *, spec: Any, **kw: Any) -> None:
        super().__init__(**kw)
        self.spec = spec
        self.add_marker(f"dex3_{spec.role}")
        self.add_marker(f"dex3_{spec.level}")
        self.user_properties += [("clause", spec.clause), ("level", spec.level), ("title", spec.title)]

    def runtest(self) -> None:
        from conformance.suite.runner import run_suite

        iut, settings = _iut(self.config)
        result = run_suite(iut, [self.spec], settings).results[0]
        self.user_properties.append(("verdict", result.verdict.value))
        if result.missing and self.spec.level == "MUST":
            raise Dex3Failure(f"INCOMPLETE INSTALLATION {self.spec.id} [MUST]: {result.missing}")
        if result.verdict.value == "skipped":
            pytest.skip(result.message)
        if result.verdict.value == "inconclusive":  # too busy to judge, even on the repeat: no failure, no pass
            pytest.skip(f"inconclusive: {result.message}")
        if result.failing:
            raise Dex3Failure(_describe(self.spec, result))

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str:
        if isinstance(excinfo.value, Dex3Failure):
            return str(excinfo.value)
        return str(super().repr_failure(excinfo))

    def reportinfo(self) -> tuple[str, int | None, str]:
        return "dex3-conformance", None, f"{self.spec.id}: {self.spec.title}"


def _describe(spec: Any, r: Any) -> str:
    lines = [f"{r.verdict.value.upper()} {spec.id} [{spec.level}, {spec.clause}] {spec.title}", r.message]
    f = r.failure
    if f is not None:
        lines += [f"case: {f.case}", f"input: {f.input}", f"expected: {f.expected}", f"got: {f.got}"]
        if f.diagnosis:
            lines.append(f"diagnosis: {f.diagnosis}")
        lines.append(f"replay: {f.replay}")
    return "\n".join(lines)


class CatalogueCollector(pytest.Collector):
    def collect(self) -> list[pytest.Item]:
        from conformance.checks.catalogue import select
        from conformance.suite.select import reachable

        roles = self.config.getoption("dex3_role")
        specs = select(roles=roles)
        if not roles:  # as `run` selects: what the IUT's adapter can reach (explicit roles: all of them)
            iut, _ = _iut(self.config)
            specs = [s for s in specs if reachable(s, iut)]
        return [CheckItem.from_parent(self, name=s.id, spec=s) for s in specs]


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:
    # tryfirst: the catalogue's items are in the list before -k / -m deselection runs on it.
    if not config.getoption("dex3_iut"):
        return
    from conformance.errors import SafetyRefusal, UserError

    collector = CatalogueCollector.from_parent(session, name="dex3-conformance")
    try:
        items.extend(collector.collect())
    except (UserError, SafetyRefusal) as exc:  # the user's options: a usage error, as under `run` (not a traceback)
        raise pytest.UsageError(f"dex3-conformance: {exc}") from None


def _iut(config: pytest.Config) -> tuple[Any, Any]:
    if "iut" not in _STATE:
        from conformance.adapters import sandbox
        from conformance.adapters.spec import open_iut
        from conformance.suite.inputs import RunInputs, run_settings

        # the one path from user input to run settings that `dex3-conformance run` takes (its
        # options only: the plugin reads no [tool.dex3-conformance] table)
        o = config.getoption
        settings, _ = run_settings(RunInputs(
            iut=o("dex3_iut"), iut_opt=o("dex3_iut_opt"), role=o("dex3_role"), side=o("dex3_side"),
            profile=o("dex3_profile"), accept=o("dex3_accept"), max_examples=o("dex3_max_examples"),
            vectors=o("dex3_vectors")))
        sandbox.set_policy("off" if o("dex3_no_sandbox") else "on")
        _STATE["iut"] = open_iut(settings.iut, **settings.iut_options)
        _STATE["settings"] = settings
    return _STATE["iut"], _STATE["settings"]


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    iut = _STATE.pop("iut", None)
    _STATE.pop("settings", None)
    if iut is not None:
        iut.close()
