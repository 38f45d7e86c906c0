"""benchmarks/optimizers.py makes its table from the cache of finished runs, whole or partial."""

from __future__ import annotations

import json
import sys

import pytest

from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import optimizers  # noqa: E402


def _cache(path, seeds_of: dict[str, int]) -> None:
    """Runs of sphere at D = 10: `seeds_of[opt]` seeds each, errors that rank aasca-robust first."""
    rank = {"aasca-robust": 1.0, "random": 5.0, "de": 2.0}
    lines = []
    for opt, n in seeds_of.items():
        for seed in range(n):
            for shifted in (True, False) if opt in optimizers.CENTRE_BIAS else (True,):
                lines.append(json.dumps({"opt": opt, "fn": "sphere", "dim": 10, "seed": seed, "shifted": shifted,
                                         "budget": 100, "best": rank[opt] + 0.01 * seed, "nfev": 100,
                                         "overhead": 1.0}))
    path.write_text("\n".join(lines) + "\n")


def _main(monkeypatch, *args: str) -> int:
    monkeypatch.setattr(sys, "argv", ["optimizers.py", "--dims", "10", "--functions", "sphere",
                                      "--budget-factor", "10", "--seeds", "6",
                                      "--optimizers", "aasca-robust", "random", "de", *args])
    return optimizers.main()


def test_a_partial_cache_makes_no_table_unless_asked(tmp_path, monkeypatch, capsys):
    cache = tmp_path / "runs.jsonl"
    _cache(cache, {"aasca-robust": 6, "random": 6, "de": 3})
    out = tmp_path / "table.md"
    assert _main(monkeypatch, "--cache", str(cache), "--report-only", "--out", str(out)) == 1
    assert not out.exists() and "runs still missing" in capsys.readouterr().err
    assert _main(monkeypatch, "--cache", str(cache), "--report-only", "--partial", "--out", str(out)) == 0
    table = out.read_text()
    assert "27 of 30 runs done" in table  # robust and random also ran centred (centre bias)
    row = next(line for line in table.splitlines() if line.startswith("| sphere |"))
    assert row.count("(n=3)") == 1  # only DE lacks seeds
    wilcoxon = next(line for line in table.splitlines() if line.startswith("| aasca-robust |"))
    # robust against itself ties, beats random on 6 paired seeds, and DE's 3 seeds are too few
    assert wilcoxon.split("|")[2:5] == [" 0/1/0 ", " 1/0/0 ", " 0/0/0 (1 n/a) "]


def test_a_complete_cache_makes_the_table_without_running(tmp_path, monkeypatch):
    cache = tmp_path / "runs.jsonl"
    _cache(cache, {"aasca-robust": 6, "random": 6, "de": 6})
    out = tmp_path / "table.md"

    def no_run(task):
        raise AssertionError(f"ran {task} although the cache holds it")

    monkeypatch.setattr(optimizers, "one", no_run)
    assert _main(monkeypatch, "--cache", str(cache), "--out", str(out)) == 0  # not --report-only: nothing to run
    table = out.read_text()
    assert "(n=" not in table and "n/a" not in table and "--partial" not in table
    assert "30 of 30 runs done" in table
    row = next(line for line in table.splitlines() if line.startswith("| sphere |"))
    medians = [float(cell.split("[")[0]) for cell in row.strip("|").split("|")[1:]]
    # per optimiser, the median over 6 seeds of the cached errors rank + 0.01 seed (3 figures shown)
    assert medians == pytest.approx([1.025, 5.025, 2.025], abs=0.006)


def test_the_centre_bias_ratio_is_shifted_over_centred_error(tmp_path, monkeypatch):
    cache = tmp_path / "runs.jsonl"
    _cache(cache, {"aasca-robust": 6, "random": 6, "de": 6})
    out = tmp_path / "table.md"
    assert _main(monkeypatch, "--cache", str(cache), "--report-only", "--out", str(out)) == 0
    row = next(line for line in out.read_text().splitlines() if line.startswith("| 10 |"))
    assert row.split("|")[2].strip() == "1"  # the same errors shifted and centred


def test_the_overhead_is_reported_per_dimension(tmp_path, monkeypatch):
    cache = tmp_path / "runs.jsonl"
    lines = []
    for dim, overhead in ((10, 1.0), (30, 3.0)):
        for opt in ("aasca-robust", "random", "de"):
            for seed in range(6):
                for shifted in (True, False) if opt in optimizers.CENTRE_BIAS else (True,):
                    lines.append(json.dumps({"opt": opt, "fn": "sphere", "dim": dim, "seed": seed,
                                             "shifted": shifted, "budget": 10 * dim, "best": 1.0 + seed,
                                             "nfev": 10 * dim, "overhead": overhead * (2 if opt == "de" else 1)}))
    cache.write_text("\n".join(lines) + "\n")
    out = tmp_path / "table.md"
    assert _main(monkeypatch, "--cache", str(cache), "--report-only", "--out", str(out), "--dims", "10", "30") == 0
    text = out.read_text()
    section = text[text.index("## Optimiser overhead"):].splitlines()
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in section if line.startswith("| 10 |") or line.startswith("| 30 |")}
    assert rows == {"10": ["1.00", "1.00", "2.00"], "30": ["3.00", "3.00", "6.00"]}
