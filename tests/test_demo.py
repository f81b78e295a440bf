"""The README's demo runs end to end (``--smoke``: one seed, a few hundred steps) and prints progress and results."""

import os
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_combination_lock_demo_smoke(tmp_path):
    env = {**os.environ, "PYTHONPATH": f"{REPO_ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    completed = subprocess.run(
        [sys.executable, str(REPO_ROOT / "examples" / "combination_lock.py"), "--smoke"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert completed.returncode == 0, completed.stderr[-3000:]
    out = completed.stdout
    assert "[plain DQN, seed 0] 120 steps" in out  # progress while plain DQN trains
    assert "[DQN + JSRL, seed 0] JSRL: the guide alone returns" in out
    assert "so the guide's return below is its success rate" in out
    assert "DQN + JSRL: opens the lock in" in out and " plain DQN: opens the lock in" in out
    assert "seed 0: the curriculum reached stage " in out


def test_the_demo_says_which_stage_a_seed_reached_and_why_it_succeeds_before_h_0():
    curriculum_line = runpy.run_path(str(REPO_ROOT / "examples" / "combination_lock.py"))["curriculum_line"]
    horizons = [14, 13, 11, 10, 8, 6, 5, 3, 2, 0]
    early = curriculum_line({"seed": 3, "stage": 0, "horizons": horizons, "success": 1.0})
    assert early.startswith("seed 3: the curriculum reached stage 0 of 9 (h = 14)")
    assert "off-policy" in early and "replay buffer holds the guide's steps" in early
    assert "off-policy" not in curriculum_line({"seed": 1, "stage": 2, "horizons": horizons, "success": 0.0})
    assert curriculum_line({"seed": 2, "stage": 9, "horizons": horizons, "success": 1.0}).endswith(
        "stage 9 of 9 (h = 0), the learner alone"
    )
