"""Which mission to inspect: its domain id, discovery range and run directory.

The `--domain` given, the one its run directory records (`--run runs/x.run`), $ROS_DOMAIN_ID,
or the newest mission under ./runs whose processes are still alive.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_sim.config.scenario import ConfigError


@dataclass(frozen=True)
class Target:
    """Where the mission runs: its domain, discovery range and (when known) run directory."""

    domain: int
    discovery: str = "localhost"
    run_dir: Path | None = None
    discovery_server: str | None = None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_run(run_dir: Path) -> dict[str, Any]:
    path = run_dir / "run.json"
    try:
        info = json.loads(path.read_text())
    except (FileNotFoundError, NotADirectoryError):
        raise ConfigError(str(run_dir), "", "no run.json here: not a run directory written by `uav-formation run`") \
            from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), "", f"unreadable run.json ({getattr(exc, 'msg', exc)})") from None
    domain = info.get("domain") if isinstance(info, dict) else None
    if not isinstance(domain, int) or isinstance(domain, bool) or not 0 <= domain <= 232:
        raise ConfigError(str(path), "", f"no ROS_DOMAIN_ID in 0..232 under 'domain' (got {domain!r})")
    return info


def live_runs(root: Path = Path("runs")) -> list[tuple[float, Path, dict[str, Any]]]:
    """Run directories under root whose worker processes are still alive, newest first."""
    found = []
    for info_path in root.rglob("run.json") if root.is_dir() else []:
        try:
            info = json.loads(info_path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        pids = list((info.get("pids") or {}).values())
        if pids and any(_alive(int(p)) for p in pids):
            found.append((info_path.stat().st_mtime, info_path.parent, info))
    return sorted(found, key=lambda x: x[0], reverse=True)


def resolve_target(domain: int | None, run: str | None, discovery: str | None,
                   discovery_server: str | None = None) -> Target:
    """--domain, else --run's run.json, else $ROS_DOMAIN_ID, else the newest live run."""
    from dataclasses import replace

    t = _resolve(domain, run, discovery)
    if discovery_server is None and t.run_dir is not None and (t.run_dir / "run.json").exists():
        with_server = json.loads((t.run_dir / "run.json").read_text()).get("discovery_server")
        discovery_server = with_server
    return replace(t, discovery_server=discovery_server)


def _resolve(domain: int | None, run: str | None, discovery: str | None) -> Target:
    if domain is not None:
        if not 0 <= domain <= 232:
            raise ConfigError("--domain", "", f"ROS_DOMAIN_ID must be in 0..232, got {domain}")
        run_dir = Path(run) if run else _run_of_domain(domain)
        return Target(domain, discovery or "localhost", run_dir)
    if run:
        info = _read_run(Path(run))
        return Target(int(info["domain"]), discovery or info.get("discovery", "localhost"), Path(run))
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if env:
        if not env.isdigit() or not 0 <= int(env) <= 232:
            raise ConfigError("ROS_DOMAIN_ID", "", f"must be an integer in 0..232, got {env!r}")
        return Target(int(env), discovery or "localhost", _run_of_domain(int(env)))
    runs = live_runs()
    if not runs:
        raise ConfigError("inspect", "", "no running mission found under ./runs; pass --domain N or --run DIR")
    _, run_dir, info = runs[0]
    return Target(int(info["domain"]), discovery or info.get("discovery", "localhost"), run_dir)


def _run_of_domain(domain: int) -> Path | None:
    for _, run_dir, info in live_runs():
        if int(info.get("domain", -1)) == domain:
            return run_dir
    return None
