"""Every example runs with --smoke and prints what its user needs: the curriculum as it advances, the final success."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
# Per script: what its output must show besides the callback's plan and outcome (in the scripts that train in-process).
EXPECTED = {
    "sac_one_line.py": ["The guide took", "SAC + JSRL alone: mean return"],
    "bc_pointmaze.py": ["BC guide alone: success", "SAC + JSRL alone: success"],
    "kuka_grasp.py": ["DQN + JSRL alone: grasp success", "after 4 expert steps"],
    "iql_pointmaze.py": ["IQL guide (20 offline updates", "IQL + JSRL alone: 1 episodes", "Curriculum plot"],
    "ppo_lock.py": ["(jsrl/guide_steps)", "environment steps (jsrl/env_steps)", "PPO + JSRL alone: opens the lock"],
    "sweep_lock.py": ["3 trials finished now", "lock8 jsrl seed 0: curriculum at stage", "| jsrl | 1 |", "jsrl over dqn"],
}
# The sweep's trials run in Ray's workers, whose output is not shown: it prints where each curriculum ended instead.
IN_PROCESS = sorted(set(EXPECTED) - {"sweep_lock.py"})
# Pictures the scripts draw into --out.
PICTURES = {"iql_pointmaze.py": ["curriculum.png"], "ppo_lock.py": ["curriculum.png"]}


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_example_smoke_run_prints_the_curriculum_and_the_final_success(script: str, tmp_path: Path):
    if script == "sweep_lock.py":
        pytest.importorskip("ray")
    env = {**os.environ, "MINARI_DATASETS_PATH": str(tmp_path / "datasets")}
    command = [sys.executable, str(EXAMPLES / script), "--smoke"]
    if script in ("bc_pointmaze.py", "iql_pointmaze.py"):
        command += ["--data-dir", str(tmp_path / "datasets")]
    if script in PICTURES or script == "sweep_lock.py":
        command += ["--out", str(tmp_path / "out")]
    result = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, f"{script} --smoke failed:\n{result.stdout}\n{result.stderr}"
    if script in IN_PROCESS:
        assert "stage horizons" in result.stdout, result.stdout
        assert "JSRL done at" in result.stdout, result.stdout
    for line in EXPECTED[script]:
        assert line in result.stdout, f"{script} did not print {line!r}:\n{result.stdout}"
    for picture in PICTURES.get(script, []):
        assert (tmp_path / "out" / picture).stat().st_size > 0
    if script == "sweep_lock.py":
        assert {"report.md", "scores.csv", "curves_lock8.png"} <= {path.name for path in (tmp_path / "out").iterdir()}
