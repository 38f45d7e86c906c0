"""Real packet loss for `run --loss P`: every mission process in its own network namespace.

The kernel here has no netem, but nftables can drop at random. Each process gets a
namespace with one veth link to a bridge (in a hub namespace). The "radio" hosts (UAV
nodes and the virtual leader) drop P % of the UDP packets they receive from other radio
hosts, with `numgen random mod 100 < P`; the ground hosts (clock, recorder) are wired:
nothing they send or receive is dropped, so the bag stays complete and the lockstep clock
is not slowed by the radio. DDS then runs over UDP only (shared memory would bypass the
network) with subnet discovery (multicast on the bridge). Needs root, `ip` and `nft`.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from dataclasses import dataclass, field

from uav_sim.config.scenario import ConfigError

SUBNET = "10.213"  # hosts 10.213.<i // 250>.<i % 250 + 2>/16 on each mission's own bridge


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


def check_support() -> None:
    """ConfigError (one line, exit 2) unless this process can build lossy namespaces."""
    if os.geteuid() != 0:
        raise ConfigError("--loss", "", "packet loss needs network namespaces and nftables: run as root")
    for tool, package in (("ip", "iproute2"), ("nft", "nftables")):
        if shutil.which(tool) is None:
            raise ConfigError("--loss", "", f"the `{tool}` command is missing (Debian package {package}; "
                              "`make setup` installs it when run as root)")


@dataclass
class NamespaceNet:
    """Namespaces <tag>h (hub, with bridge br0) and <tag>0, <tag>1, ... (one per host)."""

    tag: str
    hosts: dict[str, str] = field(default_factory=dict)  # host key -> namespace
    address: dict[str, str] = field(default_factory=dict)  # host key -> IPv4 address
    radio: set[str] = field(default_factory=set)  # host keys whose incoming radio packets are dropped
    created: list[str] = field(default_factory=list)

    def __post_init__(self):
        if not re.fullmatch(r"[a-z][a-z0-9]{0,9}", self.tag):
            raise ValueError(f"namespace tag {self.tag!r}: 1-10 lower-case letters and digits")
        try:
            self._netns(f"{self.tag}h")
            _ip("-n", f"{self.tag}h", "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            _ip("-n", f"{self.tag}h", "link", "set", "br0", "up")
        except BaseException:
            self.close()
            raise

    def _netns(self, ns: str) -> None:
        _ip("netns", "add", ns)
        self.created.append(ns)
        _ip("-n", ns, "link", "set", "lo", "up")

    def add_host(self, key: str, radio: bool) -> str:
        """A namespace for one host, linked to the bridge; radio: its link is lossy."""
        i = len(self.hosts)
        ns, here, there = f"{self.tag}{i}", f"{self.tag}v{i}", f"{self.tag}b{i}"
        self._netns(ns)
        addr = f"{SUBNET}.{i // 250}.{i % 250 + 2}"
        _ip("link", "add", here, "type", "veth", "peer", "name", there)
        _ip("link", "set", here, "netns", ns)
        _ip("link", "set", there, "netns", f"{self.tag}h")
        _ip("-n", f"{self.tag}h", "link", "set", there, "master", "br0", "up")
        _ip("-n", ns, "addr", "add", f"{addr}/16", "dev", here)
        _ip("-n", ns, "link", "set", here, "up", "multicast", "on")
        _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", here)  # DDS discovery multicast
        self.hosts[key], self.address[key] = ns, addr
        if radio:
            self.radio.add(key)
        return ns

    def set_loss(self, percent: int) -> None:
        """On every radio host: count the UDP packets from the other radio hosts, drop percent % of them."""
        if not 0 <= percent <= 100:
            raise ValueError(f"loss {percent} %: expected 0..100")
        peers = ", ".join(self.address[k] for k in sorted(self.radio))
        for key in self.radio:
            rules = (f"table inet uavloss {{\n set radio {{ type ipv4_addr; elements = {{ {peers} }}; }}\n"
                     " chain input {\n  type filter hook input priority 0; policy accept;\n"
                     "  iifname != \"lo\" ip saddr @radio meta l4proto udp counter\n"
                     f"  iifname != \"lo\" ip saddr @radio meta l4proto udp numgen random mod 100 < {percent} "
                     "counter drop\n }\n}\n")
            subprocess.run(["ip", "netns", "exec", self.hosts[key], "nft", "-f", "-"], input=rules, check=True,
                           capture_output=True, text=True, timeout=10)

    def wrap(self, key: str, cmd: list[str]) -> list[str]:
        """The command, run inside the host's namespace (ip netns exec keeps the PID)."""
        return ["ip", "netns", "exec", self.hosts[key], *cmd]

    def counters(self) -> dict[str, int]:
        """Radio UDP packets received and dropped, summed over the radio hosts (nft counters)."""
        seen = dropped = 0
        for key in self.radio:
            r = subprocess.run(["ip", "netns", "exec", self.hosts[key], "nft", "list", "table", "inet", "uavloss"],
                               capture_output=True, text=True, timeout=10)
            found = [(int(n), "drop" in line) for line in r.stdout.splitlines()
                     for n in re.findall(r"counter packets (\d+)", line)]
            seen += sum(n for n, is_drop in found if not is_drop)
            dropped += sum(n for n, is_drop in found if is_drop)
        return {"radio_packets": seen, "dropped_packets": dropped}

    def close(self) -> None:
        """Delete every namespace (their veth links go with them); idempotent."""
        for ns in reversed(self.created):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)
        self.created.clear()
