"""The dds: spec string and the network safety envelope (P-DDS-4: never domain 0 or a real
network unless told to). Pure: nothing here opens a participant."""

from __future__ import annotations

import pytest

from conformance.adapters.dds_config import (
    NetworkEnvelopeError,
    parse_body,
    target_from_body,
)
from conformance.adapters.dds_domain import domain_in_use, free_domain
from conformance.adapters.spec import IutSpecError, open_iut


def test_spec_body_parses_with_launch_last_keeping_its_commas():
    t = target_from_body("role=hand,side=right,domain=42,state_topic=rt/lf/dex3/right/state,"
                         "launch=peer --a 1,2 --domain {domain}")
    assert (t.role, t.side, t.domain) == ("hand", "right", 42)
    assert t.state_topics == ("rt/lf/dex3/right/state",)
    assert t.launch == "peer --a 1,2 --domain {domain}"
    assert t.spec() == ("dds:role=hand,side=right,domain=42,state_topic=rt/lf/dex3/right/state,"
                        "launch=peer --a 1,2 --domain {domain}")
    both = target_from_body("role=controller,side=left,domain=7")
    assert both.state_topics == ("rt/dex3/left/state", "rt/lf/dex3/left/state")  # A10: both by default
    assert '<Domain Id="7">' in both.cyclone_xml() and "<AllowMulticast>false</AllowMulticast>" in both.cyclone_xml()


@pytest.mark.parametrize("body, words", [
    ("side=left,domain=3", "role="),
    ("role=driver,side=left,domain=3", "role must be"),
    ("role=hand,side=middle,domain=3", "side must be"),
    ("role=hand,side=left,domain=x", "integer"),
    ("role=hand,side=left,domain=300", "outside"),
    ("role=hand,side=left,domain=3,state_topic=rt/dex3/right/state", "not a left state topic"),
    ("role=hand,side=left,domain=3,colour=red", "not one of"),
    ("role=hand,role=hand,side=left,domain=3", "twice"),
])
def test_bad_specs_are_configuration_errors(body, words):
    with pytest.raises(IutSpecError, match=words):
        target_from_body(body)


@pytest.mark.parametrize("body, why", [
    ("role=hand,side=left,domain=0", "domain 0 is the robot's"),
    ("role=hand,side=left,domain=5,interface=eth0", "interface 'eth0' is not loopback"),
    ("role=hand,side=left,domain=5,peers=192.168.123.161", "not a loopback address"),
])
def test_leaving_the_loopback_envelope_needs_allow_hardware(body, why):
    with pytest.raises(NetworkEnvelopeError, match="safety envelope") as exc:
        open_iut("dds:" + body)  # refused before any participant exists
    assert why in str(exc.value) and "--allow-hardware" in str(exc.value)
    assert target_from_body(body, allow_hardware=True).domain in (0, 5)


def test_unknown_adapter_options_are_refused():
    with pytest.raises(IutSpecError, match="baud"):
        open_iut("dds:role=hand,side=left,domain=5", baud=9600)
    with pytest.raises(IutSpecError, match="discovery_timeout"):
        open_iut("dds:role=hand,side=left,domain=5", discovery_timeout=-1)
    with pytest.raises(IutSpecError, match="launch"):
        open_iut("dds:role=hand,side=left,domain=5,launch=x", launch="y")


def test_parse_body_keeps_order_free_items():
    assert parse_body("domain=3 , side=left,role=hand") == {"domain": "3", "side": "left", "role": "hand"}


def test_free_domain_is_never_zero_and_unused():
    d = free_domain()
    assert 100 <= d <= 230 and not domain_in_use(d)
    with pytest.raises(ValueError):
        free_domain(0, 10)


def test_free_domains_handed_out_back_to_back_are_distinct():
    # Runs started together, before any binds its ports, must not share a domain (they would see
    # each other's endpoints: a mutant driver's run met the correct driver's writer that way).
    picked = [free_domain() for _ in range(20)]
    assert len(set(picked)) == 20 and all(100 <= d <= 230 for d in picked)
