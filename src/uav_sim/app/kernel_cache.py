"""numba's on-disk kernel cache, filled once before a multi-process mission starts.

Why: every kernel is compiled with cache=True, so a process loads it from `__pycache__` in
milliseconds, but the first run after an install (or after a kernel's source changed) has
nothing to load. Nine worker processes of a one-process-per-UAV mission then compiled the
same kernels at once on two cores: the mission's readiness took more than its 120 s, and
one compile at step 0 took more than the clock's node timeout. `prime` compiles them in one
process first (a few steps of the in-process engine on the mission's scenario, which runs the
same step functions as the nodes, and the nodes' own warm-ups), so the workers only load.

`cached()` decides without importing a kernel: every module that defines one has a numba
index file at least as new as its source.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from pathlib import Path

from uav_sim.config.scenario import Scenario

PACKAGES = ("uav_consensus", "uav_reference_ctrl", "uav_msgs_py", "uav_sim")
PRIME_STEPS = 3
_DECORATOR = re.compile(r"^\s*@njit", re.M)


def kernel_modules() -> list[Path]:
    """The source files of the project that define a numba kernel."""
    out = []
    for name in PACKAGES:
        root = Path(sys.modules[name].__file__).parent if name in sys.modules else _package_dir(name)
        out += [p for p in sorted(root.rglob("*.py")) if _DECORATOR.search(p.read_text(encoding="utf-8"))]
    return out


def _package_dir(name: str) -> Path:
    import importlib.util

    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(name)
    return Path(spec.origin).parent


def cached() -> bool:
    """Whether every kernel module has a numba index (__pycache__/<module>.*.nbi) no older than its
    source. With NUMBA_CACHE_DIR set the cache lives elsewhere, and is taken as filled; where
    __pycache__ is not writable (numba then caches per user) this says False, and every mission
    primes (a second or two of loading)."""
    import os

    if os.environ.get("NUMBA_CACHE_DIR"):
        return True
    for src in kernel_modules():
        indexes = list((src.parent / "__pycache__").glob(f"{src.stem}.*.nbi"))
        if not indexes or max(i.stat().st_mtime for i in indexes) < src.stat().st_mtime:
            return False
    return True


def prime(s: Scenario, variant: str) -> None:
    """Compile (or load) what a mission's workers run: PRIME_STEPS steps of the engine on s, the
    health checks, the Odometry codec, the formation view's and the scoring's kernels."""
    from uav_msgs_py import odometry_frames
    from uav_msgs_py.markers import FormationMarkersWriter
    from uav_sim.analysis.metrics import score_trajectory
    from uav_sim.core.health import warm_up
    from uav_sim.engine.inproc import run

    score_trajectory(run(dataclasses.replace(s, duration=PRIME_STEPS * s.dt), variant))  # and the scoring's
    warm_up()
    odometry_frames.warm_up()
    FormationMarkersWriter(2, [(0, 1)], "world")


def main() -> int:
    """`python -m uav_sim.app.kernel_cache`: fill the cache for the paper scenario (make setup)."""
    from uav_sim.config.variants import VARIANTS, load_variant

    config = Path(__file__).resolve().parents[3] / "config" / "paper.yaml"
    for variant in VARIANTS:
        s, _ = load_variant(config, variant, [])
        prime(s, variant)
    print(f"numba kernel cache: {'filled' if cached() else 'incomplete'} ({len(kernel_modules())} modules)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
