"""The command line: one entry style for the tools, one rule for bad input (a line on
stderr, exit 2), every option of a tool reachable through `muscle-ros`."""
from __future__ import annotations

import importlib
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

from muscle_ros.cli import TOOLS, main

REPO = Path(__file__).resolve().parents[1]
PRESET = REPO / "config/oculomotor.yaml"


def cli(argv, capsys) -> tuple:
    """``muscle-ros ARGV`` in this process → (exit code, stdout, stderr)."""
    with pytest.raises(SystemExit) as end:
        main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return end.value.code, out, err


@pytest.mark.parametrize("name", sorted(TOOLS))
def test_every_tool_is_main_of_argv_returning_an_exit_code(name):
    entry = importlib.import_module(TOOLS[name][0]).main
    assert list(inspect.signature(entry).parameters) == ["argv"]


def test_figures_only_is_reachable(tmp_path, capsys):
    code, out, _ = cli(["figures", "--out", tmp_path, "--only", "fig3_passive"], capsys)
    assert code == 0 and out.split() == [str(tmp_path / "fig3_passive.png")]
    assert [p.name for p in tmp_path.iterdir()] == ["fig3_passive.png"]


@pytest.mark.parametrize("argv, says", [
    (["simulate", "missing.yaml", "--out", "x.csv"], "missing.yaml: cannot read"),
    (["simulate", PRESET, "--rate", "-1", "--out", "x.csv"], "run.rate_hz: -1.0 is not > 0"),
    (["saccades", PRESET, "--amplitudes", "two", "--out", "d"], "--amplitudes: expected degrees"),
    (["reflex", PRESET, "--velocities", "-1", "--out", "d"], "--velocities: expected positive"),
    (["reflex", PRESET, "--out", "d"], "spinal.enabled is false"),
    (["sweep", PRESET, "--set", "cns.kpp=1,2", "--out", "d"], "--set cns.kpp: no such key"),
    (["sweep", PRESET, "--set", "cns.kp=1,2", "--batch", "0", "--out", "d"], "--batch 0"),
    (["plot", "missing", "--out", "x.png"], "missing: no such bag directory or CSV"),
    (["bag", "recover", "missing"], "no bag directory missing"),
    (["calibrate", "--data", "missing", "--out", "x.json"], "missing"),
    (["config", "missing.yaml"], "missing.yaml: cannot read"),
])
def test_bad_input_is_one_line_and_exit_2(argv, says, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)                 # nothing the command writes lands elsewhere
    code, out, err = cli(argv, capsys)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and err.count("\n") == 1 and says in err, err
    assert not any(tmp_path.iterdir())


def test_offline_tools_do_not_import_the_bring_up():
    """simulate, sweep, saccades and reflex layer their config in graph/config.py."""
    code = ("import sys; import muscle_ros.cli, muscle_ros.graph.config, muscle_ros.tools.sweep, "
            "muscle_ros.tools.saccades, muscle_ros.tools.reflex; "
            "print('muscle_ros.bringup' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "False"
