"""Output paths: refused in one line before any work (ConfigError), and the bag a run may replace."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from uav_sim.config.scenario import ConfigError
from uav_sim.ros.launch.protocol import run_directory


def _no_file_above(path: Path, flag: str) -> None:
    """A file where a folder of `path` must be: refused in one line (ConfigError)."""
    for parent in path.absolute().parents:
        if parent.exists() and not parent.is_dir():
            raise ConfigError(flag, "", f"{parent} is a file, so {path} cannot be written")


def check_output_file(out: str | Path, flag: str = "--out") -> None:
    """An output file's path: not a directory, and no file where a folder must be (ConfigError)."""
    path = Path(out)
    _no_file_above(path, flag)
    if path.is_dir():
        raise ConfigError(flag, "", f"{path} is a directory; give a file name")


def check_output_dir(out: str | Path, flag: str = "--out") -> None:
    """An output folder's path: not a file, and no file where a folder must be (ConfigError)."""
    path = Path(out)
    _no_file_above(path, flag)
    if path.exists() and not path.is_dir():
        raise ConfigError(flag, "", f"{path} is a file; give a folder")


def check_writable(path: Path, flag: str) -> None:
    """A folder can be made at `path`: tried in its nearest existing parent, with a temporary
    folder removed at once (permissions alone do not say it: root may write nowhere in /proc)."""
    parent = next((p for p in path.absolute().parents if p.exists()), None)
    if parent is None:
        return
    try:
        Path(tempfile.mkdtemp(prefix=".uav-formation-", dir=parent)).rmdir()
    except OSError as exc:
        raise ConfigError(flag, "", f"cannot write {path}: {parent} is not writable "
                          f"({exc.strerror or type(exc).__name__})") from None


def check_bag(bag: str | Path, overwrite: bool) -> list[Path]:
    """The bag directory and its .run folder that `overwrite` may replace (ConfigError if it
    may not): only what a previous run of ours wrote there (our scenario.yaml, run.json).
    A bag that cannot be written where it is asked for is refused too."""
    check_output_dir(bag, "--bag")
    path = Path(bag)
    run_dir = run_directory(path)
    if not path.exists() and not run_dir.exists():
        check_writable(path, "--bag")
        return []
    if not overwrite:
        raise ConfigError("--bag", "", f"{path} exists already (give --overwrite to replace it)")
    targets = []
    for target, marker in ((path, "scenario.yaml"), (run_dir, "run.json")):
        if target.exists():
            if not (target / marker).exists():
                raise ConfigError("--bag", "", f"{target} exists and is not a run of uav-formation; not removing it")
            targets.append(target)
    return targets


def prepare_bag(bag: str | Path, overwrite: bool) -> None:
    """Refuse an existing bag directory unless `overwrite`, then remove the previous run's."""
    for target in check_bag(bag, overwrite):
        shutil.rmtree(target)
