"""What the two DDS adapters (``dds.DdsIut`` and ``bridge_role.BridgeIut``) share.

- :class:`LaunchesPeer`: launching the IUT with the adapter's generated Cyclone config (a file in
  a private temporary folder, also named by ``CYCLONEDDS_URI``), inside the network sandbox the
  adapter chose (:meth:`LaunchesPeer._choose_sandbox`), stopping it and releasing the
  folder and an own capture on close. The adapter sets ``target``, ``_capture``, ``_own_capture``,
  ``_peer`` (None) and ``_config_dir`` (None) first.
- :func:`check_envelope`: with ``allow_hardware``, a command outside the safety envelope is
  refused with a SafetyRefusal before any byte goes out.
- :func:`check_discovery_timeout` and :func:`construct`: the factory's option check and its
  mapping of what the constructor raises (bad values: IutSpecError; Cyclone refusing the
  domain or config: IutUnreachable).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

from cyclonedds.core import DDSException

from conformance.adapters.dds_config import DdsTarget
from conformance.adapters.dds_domain import DomainConfigConflict
from conformance.adapters.launch import LaunchedPeer
from conformance.adapters.spec import IutSpecError
from conformance.errors import SafetyRefusal, UserError
from conformance.iut import IutCrashed, IutUnreachable


class LaunchesPeer:
    """The launched-IUT half of a DDS adapter (see the module docstring)."""

    target: DdsTarget
    allow_hardware: bool
    _capture: Any
    _own_capture: bool
    _peer: LaunchedPeer | None
    _config_dir: tempfile.TemporaryDirectory[str] | None
    sandbox: Any = None  # the NetSandbox the launched IUT and our participant share (None: host network)

    @property
    def peer(self) -> LaunchedPeer | None:
        """The launched IUT process, if the spec had ``launch=``."""
        return self._peer

    def _choose_sandbox(self, launches: bool, given: Any = None) -> Any:
        """The sandbox for this adapter: ``given`` (an adapter that launched the IUT itself), else
        the process's one when it launches the IUT (None without launch, on hardware, or with the
        policy off); set before the participant exists, which must live in the same namespace."""
        from conformance.adapters.sandbox import sandbox_for_launch

        self.sandbox = given if given is not None else (
            sandbox_for_launch(self.allow_hardware) if launches else None)
        return self.sandbox

    def _launch_peer(self, cmd: str, env: dict[str, str] | None, cwd: str | None, *, prefix: str,
                     **placeholders: Any) -> None:
        """Start ``cmd`` with ``{domain}``, ``{side}``, ``{config}`` and ``placeholders`` filled in."""
        self._config_dir = tempfile.TemporaryDirectory(prefix=prefix)
        config = Path(self._config_dir.name) / "cyclonedds.xml"
        config.write_text(self.target.cyclone_xml(), encoding="utf-8")
        child_env = dict(os.environ if env is None else env, CYCLONEDDS_URI=f"file://{config}")
        self._peer = LaunchedPeer(cmd, env=child_env, cwd=cwd, sandbox=self.sandbox, domain=self.target.domain,
                                  side=self.target.side, config=str(config), **placeholders)
        if self._capture is not None:
            self._capture.event("dds", "start", argv=self._peer.argv, pid=self._peer.proc.pid)

    def _stop_peer(self) -> None:
        """Stop the launched IUT (its whole process group), noting how it ended in the capture."""
        if self._peer is not None:
            self._peer.stop()
            if self._capture is not None:
                self._capture.event("dds", "close", exit=self._peer.describe_exit())
            self._peer.close()

    def _release(self) -> None:
        """Remove the generated config and close the capture if the adapter opened it."""
        if self._config_dir is not None:
            self._config_dir.cleanup()
        if self._capture is not None and self._own_capture:
            self._capture.close()


def check_envelope(cmd_json: dict[str, Any], side: str) -> None:
    """SafetyRefusal if the command (JSON mapping) lies outside ``conformance.safety.ENVELOPE``."""
    from conformance.safety import ENVELOPE

    problems = ENVELOPE.violations(cmd_json, side)
    if problems:
        raise SafetyRefusal("refused: a command outside the safety envelope towards real hardware: "
                         + "; ".join(problems[:3]))


def check_discovery_timeout(options: dict[str, Any], default: float) -> None:
    timeout = options.get("discovery_timeout", default)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout <= 600:
        raise IutSpecError(f"dds: discovery_timeout must be a number of seconds in (0, 600], not {timeout!r}")


def construct(cls: Any, target: DdsTarget, allow: bool, options: dict[str, Any]) -> Any:
    """``cls(target, allow_hardware=allow, **options)``, its failures as spec or reachability errors."""
    try:
        return cls(target, allow_hardware=allow, **options)
    except (IutSpecError, IutUnreachable):
        raise
    except UserError as exc:  # an option out of range (the simulated hand's, a profile...); a bug stays a bug
        raise IutSpecError(f"dds: {exc}") from None
    except (DDSException, OSError, DomainConfigConflict) as exc:  # Cyclone refused the domain/config: nothing reachable
        raise IutUnreachable(f"{target.spec()}: cannot create the DDS participant: {type(exc).__name__}: {exc}") from exc


def silence_causes(domain: int, launched: bool) -> str:
    """The likely causes of silence, named in every silence message (docs/suite.md, exit codes)."""
    return ("likely causes: the IUT is not running, or runs on another DDS domain than "
            f"{domain}; it uses other topic names or another role; the IUT ignored {{config}}/CYCLONEDDS_URI and "
            "chose another network interface (the harness listens on loopback only"
            + (", and hands the launched program its config as {config} and CYCLONEDDS_URI" if launched else
               ": point the IUT at a loopback Cyclone config") + ")")


def exited_error(label: str, peer: LaunchedPeer, discovered: bool) -> IutCrashed | IutUnreachable:
    """How a launched IUT's exit is reported: before any of its endpoints appeared it never
    reached the harness (IutUnreachable: a usage error, a missing library; exit 3); after, it
    crashed (IutCrashed, a verdict)."""
    out = peer.output_tail()[-1500:] or "(none)"
    if discovered:
        return IutCrashed(f"{label}: the launched IUT {peer.describe_exit()} after its endpoints were discovered; "
                          f"output: {out}")
    return IutUnreachable(f"{label}: the launched IUT {peer.describe_exit()} before any of its endpoints appeared "
                          f"(a usage error, a missing library?); output: {out}")


HARNESS_QOS = {"reliability": "reliable", "durability": "volatile"}


def discovery_details(cause: str, announced: list[Any], needs: str, wait: float, **extra: Any) -> dict[str, Any]:
    """The structured details of a discovery failure for the JSON report: what was discovered
    (each remote endpoint on the role's topics with its type, identifiers and QoS), what the role
    needs, and the harness's own QoS."""
    return {"cause": cause, "needs": needs, "waited_s": wait, "harness_qos": HARNESS_QOS,
            "discovered": [{"topic": a.topic_name, "endpoint": "writer" if a.kind == "publication" else "reader",
                            "type_name": a.type_name, "minimal": a.minimal, "complete": a.complete,
                            "qos": {"reliability": a.reliability, "durability": a.durability},
                            "participant": str(a.participant_key)} for a in announced], **extra}
