"""`c4il match`: the table, --json, --plot, options and errors, through the real dispatcher and script."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from c4il_learner.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_json_output_is_parseable(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["match", "inverted_double_pendulum", "inverted_pendulum", "--json", "--preset", "thesis"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["learner_nodes"] == ["slider", "hinge", "hinge2", "tip"]
    assert out["expert_nodes"] == ["slider", "hinge", "tip"]
    assert ["slider", "slider"] in out["pairs"] and ["hinge", "hinge"] in out["pairs"]
    assert {p[0] for p in out["pairs"]} == set(out["learner_nodes"])
    assert {p[1] for p in out["pairs"]} == set(out["expert_nodes"])
    assert out["distance"] >= 0 and 0 < out["reward"] <= 1
    assert out["solve_seconds"] > 0


def test_table_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["match", "cartpole", "inverted_pendulum"]) == 0
    out = capsys.readouterr().out
    assert "learner node" in out and "expert node" in out and "score" in out
    assert "cart_slider" in out and "reward r =" in out


def test_plot_writes_a_valid_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "m.png"
    assert main(["match", "inverted_double_pendulum", "inverted_pendulum", "--plot", str(target)]) == 0
    data = target.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 5000
    assert "plot written" in capsys.readouterr().out


def test_options_reach_the_model(capsys: pytest.CaptureFixture[str]) -> None:
    args = [
        "match",
        "inverted_pendulum",
        "inverted_pendulum",
        "--json",
        "--learner-q",
        "slider=0.5,hinge=0.2",
    ]
    assert main([*args, "--w-rot", "0", "--normalise", "--sigma-e", "0.05", "--sigma-s", "off"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sigma_e"] == 0.05
    assert out["distance"] > 0  # the learner's reference differs from the expert's
    assert (
        main(["match", "inverted_pendulum", "inverted_pendulum", "--json", "--expert-q", "[0.1, 0.0]"]) == 0
    )
    assert json.loads(capsys.readouterr().out)["distance"] > 0


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["match", "wheelbarrow", "inverted_pendulum"], "neither a built-in robot"),
        (["match", "inverted_pendulum", "missing/file.urdf"], "not found"),
        (["match", "inverted_pendulum", "inverted_pendulum", "--learner-q", "slider=1"], "missing joints"),
        (["match", "inverted_pendulum", "inverted_pendulum", "--learner-q", "slider"], "name=value"),
        (["match", "inverted_pendulum", "inverted_pendulum", "--tau", "0"], "tau must be"),
    ],
)
def test_errors_are_reported_not_raised(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    assert expected in capsys.readouterr().err


def test_installed_script_runs_as_a_process(tmp_path: Path) -> None:
    script = Path(sys.executable).parent / "c4il"
    assert script.exists()
    target = tmp_path / "p.png"
    proc = subprocess.run(
        [
            str(script),
            "match",
            "inverted_double_pendulum",
            "inverted_pendulum",
            "--json",
            "--preset",
            "thesis",
            "--plot",
            str(target),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["pairs"][0] == ["slider", "slider"]
    assert target.read_bytes()[:8] == PNG_MAGIC


def test_the_cheetah_to_ant_choices_reach_the_model(capsys: pytest.CaptureFixture[str]) -> None:
    rest = "hip_1=0,ankle_1=0.524,hip_2=0,ankle_2=-0.524,hip_3=0,ankle_3=-0.524,hip_4=0,ankle_4=0.524"
    assert (
        main(["match", "ant", "half_cheetah", "--json", "--learner-q", rest, "--expert-held", "rootx"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    pairs = dict(map(tuple, out["pairs"]))
    # Ant-v5 runs along +x: legs 1 and 4 are its front legs, 2 and 3 its back legs
    assert (
        pairs["foot_1"] == pairs["foot_4"] == "ffoot_tip"
        and pairs["foot_2"] == pairs["foot_3"] == "bfoot_tip"
    )
    assert main(["match", "ant", "half_cheetah", "--expert-held", "tail"]) == 2
    assert "expert_held names joints ['tail']" in capsys.readouterr().err


ROBOTS = Path(__file__).resolve().parent / "data" / "robots"


def test_the_found_base_frames_are_reported(capsys: pytest.CaptureFixture[str]) -> None:
    """iCub's base has x backward: the default preset finds its frame turned half a turn about up,
    from its legs, mirror plane and knees, and says so in --json and in the table."""
    icub, talos = str(ROBOTS / "icub.urdf"), str(ROBOTS / "talos.urdf")
    assert main(["match", icub, talos, "--json"]) == 0
    frames = json.loads(capsys.readouterr().out)["base_frames"]
    np.testing.assert_allclose(frames["learner"]["rotation"], np.diag([-1.0, -1.0, 1.0]), atol=1e-3)
    assert frames["learner"]["cues"] == {"up": "legs", "forward": "mirror plane", "front": "knees"}
    np.testing.assert_allclose(frames["expert"]["rotation"], np.eye(3), atol=1e-3)
    assert main(["match", icub, talos]) == 0
    assert "learner iCub base frame: forward -x, left -y, up +z (up from legs" in capsys.readouterr().out
    assert main(["match", icub, talos, "--learner-axes=-x,z", "--json"]) == 0
    named = json.loads(capsys.readouterr().out)["base_frames"]["learner"]
    assert named["cues"] == {"up": "named", "forward": "named", "front": "named"}
