"""The benchmark: smoke runs, no timed assertions (the numbers are in docs/benchmarks.md)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from muscle_ros.tools import bench

REPO = Path(__file__).resolve().parents[1]


def positive(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value > 0


def test_models_and_offline_report(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--only", "models,offline", "--points", "20000",
                       "--offline-s", "0.3", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    for key in ("control_evals_per_s", "evaluation_evals_per_s", "control_scalar_us",
                "evaluation_scalar_us"):
        assert positive(res["models"][key]), key
    assert positive(res["offline"]["rtf"]) and res["offline"]["rate_hz"] == 1000.0
    assert res["machine"]["nproc"] >= 1 and res["date"]
    names = [t["target"] for t in res["targets"]]
    assert any("offline" in n for n in names) and any("control" in n for n in names)
    assert "models (one core)" in capsys.readouterr().out


def test_scaling_configs_and_fit():
    from muscle_ros.graph.build import all_blocks
    from muscle_ros.graph.schema import validate
    config = validate(bench.muscle_config(6, rate_hz=1000.0))
    assert [m["direction"] for m in config.muscles] == [1, -1] * 3
    assert config.dt == 1e-3 and len(all_blocks(config)) == 2 + 2 * 6 + 1
    fit = bench.linear_fit([2, 6, 12, 24], [3.0, 7.0, 13.0, 25.0])
    assert fit["r2"] == pytest.approx(1.0) and fit["slope"] == pytest.approx(1.0)
    assert bench.offline_step(bench.muscle_config(2, rate_hz=1000.0), 0.05)["step_us"] > 0


def test_targets_and_table_of_a_report():
    res = {"machine": {"nproc": 2}, "date": "2026-12-14",
           "models": {"control_evals_per_s": 3e7, "evaluation_evals_per_s": 1.2e7,
                      "control_scalar_us": 2.0, "evaluation_scalar_us": 5.0},
           "offline": {"rtf": 25.0, "sim_s": 1.0, "step_us": 40.0},
           "stepped": {"ticks": 11, "runs": {"multi": [{}]}, "processes": 7,
                       "answers_single_process": 7, "step_ms_multiprocess": 3.0,
                       "bare_step_ms_multiprocess": 2.0, "step_ms_single_process": 1.0,
                       "bare_step_ms_single_process": 1.0}}
    rows = {r["target"]: r["met"] for r in bench.targets(res)}
    assert rows["control ≥ 3× evaluation model"] is False
    assert rows["stepped, processes: step ≤ 1.25× bare barrier"] is False
    assert rows["stepped, single process: step ≤ 1.25× bare barrier"] is True
    res["targets"] = bench.targets(res)
    text = bench.table(res)
    assert "MISSED" in text and "met" in text


@pytest.mark.ros
def test_tiny_stepped_measurement(tmp_path):
    """The default graph in one process for 50 ticks, and a bare barrier of 2 nodes."""
    b = bench.Bench(dict(bench.QUICK), tmp_path, bench.free_domain())
    try:
        graph = b.stepped_graph(bench.default_config(), 0.25, "single", timeout=60)
        bare = b.stepped_bare(1, 2, 51, timeout=60)
    finally:
        b.procs.close()
    assert "error" not in graph, graph
    assert graph["ticks"] == 51 and positive(graph["step_ms"])
    assert "error" not in bare, bare
    assert bare["ticks"] == 51 and positive(bare["step_ms"])


@pytest.mark.slow
def test_quick_bench_end_to_end(tmp_path, ros_env):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "muscle_ros.cli", "bench", "--quick", "--json",
                           str(out)], env=ros_env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    res = json.loads(out.read_text())
    for path in ("models.control_evals_per_s", "models.evaluation_evals_per_s",
                 "models.control_scalar_us", "models.evaluation_scalar_us", "offline.rtf",
                 "realtime.processes", "realtime.max_rate_hz", "realtime.bare_max_rate_hz",
                 "realtime.hop_p50_ms", "realtime.hop_p99_ms", "realtime.bare_hop_p50_ms",
                 "realtime.bare_hop_p99_ms", "realtime.loop_p99_ms",
                 "realtime.cpu_percent_total", "stepped.step_ms_multiprocess",
                 "stepped.bare_step_ms_multiprocess", "stepped.step_ms_single_process",
                 "stepped.bare_step_ms_single_process"):
        section, key = path.split(".")
        assert key in res[section], path
        assert res[section][key] is not None and res[section][key] >= 0, path
    assert len(res["scaling"]["offline_step_us"]) == len(res["scaling"]["muscles"])
