"""Fig. 2 (single NRB peak turning in place at home), the scripted route, the PNG commands,
and the probes of envs/probes.py as diagnostics subcommands."""

from __future__ import annotations

import numpy as np
import pytest

from torch_homing.envs import diagnostics as dg
from torch_homing.envs import probes
from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv


def test_fig2_single_peak_at_zero():
    env = KheperaHomingEnv()
    angles, nrb = dg.turn_in_place_nrb(env, step_deg=3.0)
    rep = dg.single_peak_report(angles, nrb)
    assert rep["ok"], rep
    assert rep["peak"] == pytest.approx(1.0) and rep["peak_deg"] == 0.0
    env.close()


def test_single_peak_check_can_fail():
    a = np.arange(-90, 91, 3.0)
    one = np.exp(-((a / 15) ** 2))
    assert dg.single_peak_report(a, one)["ok"]
    assert not dg.single_peak_report(a, np.exp(-(((a - 30) / 15) ** 2)))["peak_at_zero"]
    two = one + 0.8 * np.exp(-(((a - 60) / 10) ** 2))
    assert not dg.single_peak_report(a, two)["no_second_peak"]
    bumpy = one.copy()
    bumpy[a == 9] += 0.2  # a rise inside the main lobe
    assert not dg.single_peak_report(a, bumpy)["lobe_monotone"]
    assert not dg.single_peak_report(a, 0.9 + 0.02 * one)["ends_low"]


def test_scripted_route_reaches_home_in_150_to_175_steps():
    rep = dg.drive_route()
    assert rep["terminated"]
    assert 150 <= rep["steps"] <= 175
    assert rep["positional_rms_m"] < 0.01


def test_fig2_and_view_commands_write_pngs(tmp_path):
    assert dg.main(["fig2", "--out", str(tmp_path / "f.png"), "--step-deg", "10"]) == 0
    assert dg.main(["view", "--out", str(tmp_path / "v.png"), "--camera", "32", "24"]) == 0
    for name in ("f.png", "v.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


# The probes (envs/probes.py) as diagnostics subcommands, end to end at tiny sizes: each parses
# its options, runs, and prints its answer in the shape docs/learning.md quotes.
def test_probe_features_command_prints_one_row_per_fovy(capsys):
    assert dg.main(["probe-features", "--fovy", "90", "--poses", "10", "--seed", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("10 random free poses, seed 1;")
    rows = [line for line in out if line.startswith("| ")]
    assert len(rows) == 2 and rows[1].startswith("| 90° |")  # the header, then one row
    assert len(rows[1].split("|")) == 10


def test_imitate_route_command_fits_and_drives(capsys):
    argv = ["imitate-route", "--episodes", "1", "--trials", "2", "--max-steps", "20"]
    assert dg.main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert (
        out[0].startswith("20 views of 774 features, σ̂² ")
        and "reproduces the driver's action on" in out[0]
    )
    for line, kind in zip(out[1:], ("train", "random"), strict=True):
        assert line.startswith(f"greedy linear policy from {kind} starts")
        assert len(line.split(": ")[1].split()) == 2  # one episode length per trial


def test_random_walk_command_reports_every_psi(capsys):
    assert dg.main(["random-walk", "--episodes", "2", "--steps", "10", "--freeze-sigma2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("sigma2 at the end: ")
    assert [line.split(":")[0] for line in out[1:]] == [f"psi {p}" for p in probes.PSIS]
    assert all("/2 episodes" in line for line in out[1:])


def test_value_fit_command_reports_every_fit(capsys):
    argv = ["value-fit", "--episodes", "4", "--psi-upper", "0.93", "--max-steps", "100"]
    assert dg.main([*argv, "--passes", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "episodes reached home" in out[0] and out[1].startswith("ridge least squares")
    assert sum(line.startswith("LSTD(λ=") for line in out) == 4
    assert sum(line.startswith("online TD(λ=") and "1 passes" in line for line in out) == 6


def test_probes_refuse_too_little_data_naming_the_fix(capsys):
    assert dg.main(["probe-features", "--poses", "5"]) == 2
    assert "at least 10 poses" in capsys.readouterr().err
    argv = ["value-fit", "--episodes", "1", "--psi-upper", "0.999", "--max-steps", "5"]
    assert dg.main(argv) == 2
    assert "raise --episodes" in capsys.readouterr().err
