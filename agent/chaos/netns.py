"""One Linux network namespace per robot host, joined by a bridge: a multi-host fleet on one machine.

```
  <lab>-h0 (10.77.0.1)   <lab>-h1 (10.77.0.2)  ...        robots: eth0 in their own namespace
        |  veth               |  veth
  +-----vh0------------------vh1----- br0 (10.77.0.254) --+   <lab>-br: the bridges, and the
  |                                   br1 (no address)    |   observer / order source
  +-------------------------------------------------------+
```
Agents listen on their host's address and dial every other robot's (the explicit connect
endpoints of ``deploy/fleets/three-hosts.toml``), so the fleet runs exactly as on several
machines.  :meth:`NetLab.cut` takes a host's link down (its veth on the bridge side),
:meth:`NetLab.heal` brings it up; :meth:`NetLab.split` moves hosts to ``br1`` (a second
segment: they see each other, not the rest), :meth:`NetLab.join` moves them back.  This
kernel has no ``netem`` and no iptables (``/work/shared/findings``), so links are cut,
not degraded: message delay, duplication and reordering come from
:mod:`tendernet.protocol.faults`.

Nothing touches the machine's own namespace: every address, bridge and link lives in
namespaces the lab creates and :meth:`NetLab.close` deletes.  Needs root and ``ip``;
:func:`unavailable` says why not.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess

__all__ = ["SUBNET", "NetLab", "NetnsError", "unavailable"]

SUBNET = "10.77.0"  # inside the lab's own namespaces only: the same in every lab
OBSERVER_ADDR = f"{SUBNET}.254"
PORT = 7447
IP_TIMEOUT_S = 10.0
_counter = itertools.count()
_checked: str | None = None


class NetnsError(RuntimeError):
    """An ``ip`` command failed; the message names it."""


def _ip(*args: str) -> None:
    res = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=IP_TIMEOUT_S, check=False)
    if res.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {' '.join(res.stderr.split()) or f'status {res.returncode}'}")


def unavailable() -> str | None:
    """Why network-namespace scenarios cannot run here (None: they can); probed once."""
    global _checked
    if _checked is not None:
        return _checked or None
    reason = ""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        reason = "network namespaces need root (run as root, or skip the partition scenarios)"
    elif shutil.which("ip") is None:
        reason = "the `ip` command (iproute2) is not installed"
    else:
        probe = f"tnprobe{os.getpid()}"
        try:
            _ip("netns", "add", probe)
            _ip("-n", probe, "link", "add", "pv0", "type", "veth", "peer", "name", "pv1")
            _ip("-n", probe, "link", "add", "pbr", "type", "bridge")
        except (NetnsError, OSError, subprocess.TimeoutExpired) as exc:
            reason = f"cannot create a network namespace with a veth and a bridge ({exc})"
        finally:
            subprocess.run(["ip", "netns", "del", probe], capture_output=True, timeout=IP_TIMEOUT_S, check=False)
    _checked = reason
    return reason or None


class NetLab:
    """``n`` host namespaces on a bridge namespace; a context manager that deletes them all."""

    def __init__(self, n: int, name: str | None = None) -> None:
        self.n = n
        self.name = name or f"tnc{os.getpid()}x{next(_counter)}"
        self.bridge_ns = f"{self.name}-br"
        self.hosts = [f"{self.name}-h{k}" for k in range(n)]
        self._created: list[str] = []

    # --- addresses -------------------------------------------------------------------

    def addr(self, k: int) -> str:
        return f"{SUBNET}.{k + 1}"

    def endpoint(self, k: int, port: int = PORT) -> str:
        return f"tcp/{self.addr(k)}:{port}"

    def prefix(self, k: int) -> list[str]:
        """The command prefix that runs a program on host ``k`` (``ip netns exec`` execs in place:
        the PID is the program's, so it is signalled directly)."""
        return ["ip", "netns", "exec", self.hosts[k]]

    def observer_prefix(self) -> list[str]:
        return ["ip", "netns", "exec", self.bridge_ns]

    # --- lifetime --------------------------------------------------------------------

    def create(self) -> NetLab:
        try:
            self._add(self.bridge_ns)
            b = ("-n", self.bridge_ns)
            _ip(*b, "link", "set", "lo", "up")
            for br in ("br0", "br1"):
                _ip(*b, "link", "add", br, "type", "bridge")
                _ip(*b, "link", "set", br, "up")
            _ip(*b, "addr", "add", f"{OBSERVER_ADDR}/24", "dev", "br0")
            for k, host in enumerate(self.hosts):
                self._add(host)
                _ip("-n", host, "link", "set", "lo", "up")
                _ip(*b, "link", "add", f"vh{k}", "type", "veth", "peer", "name", "eth0", "netns", host)
                _ip(*b, "link", "set", f"vh{k}", "master", "br0")
                _ip(*b, "link", "set", f"vh{k}", "up")
                _ip("-n", host, "addr", "add", f"{self.addr(k)}/24", "dev", "eth0")
                _ip("-n", host, "link", "set", "eth0", "up")
        except BaseException:
            self.close()
            raise
        return self

    def _add(self, ns: str) -> None:
        _ip("netns", "add", ns)
        self._created.append(ns)

    def close(self) -> None:
        """Delete every namespace this lab created (their links go with them)."""
        for ns in reversed(self._created):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=IP_TIMEOUT_S, check=False)
        self._created.clear()

    def __enter__(self) -> NetLab:
        return self.create()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- faults ----------------------------------------------------------------------

    def cut(self, k: int) -> None:
        _ip("-n", self.bridge_ns, "link", "set", f"vh{k}", "down")

    def heal(self, k: int) -> None:
        _ip("-n", self.bridge_ns, "link", "set", f"vh{k}", "up")

    def split(self, ks: list[int]) -> None:
        for k in ks:
            _ip("-n", self.bridge_ns, "link", "set", f"vh{k}", "master", "br1")

    def join(self, ks: list[int]) -> None:
        for k in ks:
            _ip("-n", self.bridge_ns, "link", "set", f"vh{k}", "master", "br0")
