"""pytest items for fuzz campaigns, so a campaign runs in parallel with pytest-xdist (issue 6 item 7).

    pytest -p xdist -n 4 --dex3-fuzz codec --dex3-fuzz-iut SPEC --dex3-fuzz-items 8 \\
           --dex3-fuzz-cases 20000 --dex3-fuzz-mode nightly --dex3-fuzz-db redis://HOST:6379/0 \\
           --dex3-findings DIR

Loaded with the project's pytest plugin (``conformance.pytest_plugin`` lists it). Without
``--dex3-fuzz`` it adds nothing. With it, the session holds ``--dex3-fuzz-items`` items
``dex3-fuzz::TARGET[k]`` (node ids ``dex3-fuzz::TARGET[k]``), each one campaign shard of the
given budget (``--dex3-fuzz-cases`` or ``--dex3-fuzz-budget``) against ``--dex3-fuzz-iut``
(default: as ``dex3-conformance fuzz``). xdist spreads the shards over its workers; every shard
uses the same example database (``--dex3-fuzz-db``: a directory or, across machines, Redis), so
what one worker finds any other replays (``--dex3-fuzz-replay-db``: replay only what the database
holds). Shard ``k`` is seeded ``seed + k`` in ``ci`` mode (or with ``--dex3-fuzz-seed``);
``nightly`` shards explore at random (and only ``nightly`` reads the database back: Hypothesis
ignores it under a forced seed). Findings go to ``--dex3-findings`` (shared by the workers) with
their one-line replay command; a shard with findings fails with them. Each item records the
properties ``worker`` (xdist's worker id, ``main`` without xdist), ``cases``, ``cases_per_s``,
``findings`` (ids) and ``db_saves`` (examples this shard stored in the database), so a JUnit
report shows who did what.
"""

from __future__ import annotations

import os
from typing import Any

import pytest

TARGETS = ("codec", "bridge", "reader", "hand")


def pytest_addoption(parser: pytest.Parser) -> None:
    g = parser.getgroup("dex3-fuzz", "Dex3-1 fuzz campaigns as test items")
    g.addoption("--dex3-fuzz", default=None, choices=TARGETS, metavar="TARGET",
                help="run fuzz campaign shards against --dex3-fuzz-iut as test items")
    g.addoption("--dex3-fuzz-iut", default=None, metavar="SPEC", help="IUT spec (default: as dex3-conformance fuzz)")
    g.addoption("--dex3-fuzz-iut-opt", action="append", default=[], metavar="KEY=VALUE")
    g.addoption("--dex3-fuzz-items", type=int, default=4, help="campaign shards (items) (default 4)")
    g.addoption("--dex3-fuzz-cases", type=int, default=None, help="case budget per shard")
    g.addoption("--dex3-fuzz-budget", default=None, help="time budget per shard: 30s, 5m")
    g.addoption("--dex3-fuzz-mode", choices=["ci", "nightly"], default="ci")
    g.addoption("--dex3-fuzz-seed", type=int, default=None, help="base seed: shard k uses seed + k")
    g.addoption("--dex3-fuzz-db", default=None, help="example database: a directory, redis://HOST:PORT/N, none")
    g.addoption("--dex3-fuzz-replay-db", action="store_true", help="only replay what the database holds")
    g.addoption("--dex3-fuzz-profile", default="dex3")
    g.addoption("--dex3-findings", default=None, help="findings directory (default as dex3-conformance fuzz)")


class FuzzFindings(Exception):
    """A shard found something; its text lists the findings and their replay commands."""


class FuzzItem(pytest.Item):
    def __init__(self, *, shard: int, **kw: Any) -> None:
        super().__init__(**kw)
        self.shard = shard

    def _config(self) -> Any:
        from conformance.adapters.spec import parse_options
        from conformance.fuzz.campaign import CampaignConfig
        from conformance.fuzz.campaign_base import DEFAULT_IUT
        from conformance.fuzz.inputs import TARGET_IUTS, parse_budget

        o = self.config.getoption
        target = o("dex3_fuzz")
        iut = o("dex3_fuzz_iut") or TARGET_IUTS.get(target, DEFAULT_IUT)
        mode, base = o("dex3_fuzz_mode"), o("dex3_fuzz_seed")
        seed = (base or 0) + self.shard if base is not None or mode == "ci" else None
        budget = o("dex3_fuzz_budget")
        return CampaignConfig(iut=iut, iut_options=parse_options(o("dex3_fuzz_iut_opt")), target=target,
                              budget_s=parse_budget(budget) if budget else None, cases=o("dex3_fuzz_cases"),
                              seed=seed, mode=mode, findings=o("dex3_findings"), database=o("dex3_fuzz_db"),
                              profile=o("dex3_fuzz_profile"), replay_database_only=o("dex3_fuzz_replay_db"),
                              progress=False)

    def runtest(self) -> None:
        from conformance.fuzz.campaign import Campaign

        camp = Campaign(self._config())
        result = camp.run()
        saves = getattr(camp.database, "saves", 0)
        self.user_properties += [("worker", os.environ.get("PYTEST_XDIST_WORKER", "main")),
                                 ("cases", result.cases), ("cases_per_s", round(result.cases_per_s)),
                                 ("findings", " ".join(f.id for f in result.findings)), ("db_saves", saves)]
        if result.findings:
            lines = [(f"{len(result.findings)} finding(s) in {result.cases} cases ({camp.cfg.iut}, shard {self.shard}, "
                      f"seed {camp.cfg.seed}):")]
            for f in result.findings:
                lines += [f"  {f.id} {f.summary()}", f"    replay: {f.replay_command(camp.store.root)}"]
            raise FuzzFindings("\n".join(lines))

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str:
        if isinstance(excinfo.value, FuzzFindings):
            return str(excinfo.value)
        return str(super().repr_failure(excinfo))

    def reportinfo(self) -> tuple[str, int | None, str]:
        return "dex3-fuzz", None, f"fuzz {self.config.getoption('dex3_fuzz')} shard {self.shard}"


class FuzzCollector(pytest.Collector):
    def collect(self) -> list[pytest.Item]:
        target = self.config.getoption("dex3_fuzz")
        n = max(1, self.config.getoption("dex3_fuzz_items"))
        return [FuzzItem.from_parent(self, name=f"{target}[{k}]", shard=k) for k in range(n)]


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:
    # tryfirst: the shards are in the list before -k / -m deselection runs on it.
    if not config.getoption("dex3_fuzz"):
        return
    items.extend(FuzzCollector.from_parent(session, name="dex3-fuzz").collect())
