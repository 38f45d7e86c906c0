"""numba's kernel cache is filled once before a multi-process mission (app.kernel_cache)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from uav_sim.app import kernel_cache


def test_the_kernel_modules_are_found_by_their_decorators():
    names = {p.name for p in kernel_cache.kernel_modules()}
    assert {"vehicle.py", "odometry_frames.py", "consensus.py", "safety_filter.py"} <= names
    assert "kernel_cache.py" not in names  # it names the decorator, it defines no kernel


def test_a_module_without_an_index_or_newer_than_it_is_not_cached(tmp_path, monkeypatch):
    src = tmp_path / "mod.py"
    src.write_text("@njit\ndef f(): pass\n")
    monkeypatch.setattr(kernel_cache, "kernel_modules", lambda: [src])
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert not kernel_cache.cached()  # never compiled
    index = tmp_path / "__pycache__" / "mod.f-1.py311.nbi"
    index.parent.mkdir()
    index.write_bytes(b"")
    os.utime(src, (index.stat().st_mtime + 10,) * 2)
    assert not kernel_cache.cached()  # the source changed since
    os.utime(index, (src.stat().st_mtime + 10,) * 2)
    assert kernel_cache.cached()


def test_prime_leaves_the_nodes_kernels_compiled(tmp_path):
    """In a fresh process: after prime, warming up as a node does compiles nothing more."""
    code = ("from uav_sim.config.variants import load_variant\n"
            "from uav_sim.app import kernel_cache\n"
            "from uav_msgs_py import odometry_frames as f\n"
            "from uav_consensus import consensus\n"
            f"s, _ = load_variant({str(Path(__file__).parents[2] / 'config' / 'paper.yaml')!r}, 'ref_pd', [])\n"
            "kernel_cache.prime(s, 'ref_pd')\n"
            "print(all(len(k.signatures) for k in (f.encode_values, f.decode_values, f.as_heard)),"
            " sum(len(getattr(consensus, n).signatures) for n in dir(consensus)"
            " if hasattr(getattr(consensus, n), 'signatures')) > 0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "True"]
