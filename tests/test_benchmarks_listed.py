"""`make bench` (benchmarks/run_all.py) runs every benchmark in benchmarks/."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_run_all_lists_every_benchmark_and_nothing_else():
    spec = importlib.util.spec_from_file_location("run_all", ROOT / "benchmarks" / "run_all.py")
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    on_disk = sorted(p.stem.removeprefix("bench_") for p in (ROOT / "benchmarks").glob("bench_*.py"))
    assert sorted(run_all.BENCHMARKS) == on_disk


def test_makefile_bench_target_runs_run_all():
    text = (ROOT / "Makefile").read_text()
    assert "benchmarks/run_all.py" in text.split("bench:", 1)[1].split("\n\n", 1)[0]
