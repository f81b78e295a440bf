"""
Every example runs with --smoke and prints what its user needs: the curriculum as it advances, the final success
(sweep_lock.py, whose trials run in Ray's workers: test_sweep_ray.py, beside a running cluster).
"""

import re
import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
README = EXAMPLES.parent / "README.md"
# Per script: what its output must show besides the callback's plan and outcome.
EXPECTED = {
    "sac_one_line.py": ["The guide took", "SAC + JSRL alone: mean return"],
    "bc_pointmaze.py": ["BC guide alone: success", "SAC + JSRL alone: success"],
    "kuka_grasp.py": ["DQN + JSRL alone: grasp success", "after 4 expert steps"],
    "iql_pointmaze.py": ["IQL guide (20 offline updates", "IQL + JSRL alone: 1 episodes", "Curriculum plot"],
    "ppo_lock.py": [
        "(jsrl/guide_steps)",
        "environment steps (jsrl/env_steps)",
        "PPO + JSRL alone: opens the lock",
        "plain PPO (",
    ],
}
# Pictures the scripts draw into --out.
PICTURES = {"iql_pointmaze.py": ["curriculum.png"], "ppo_lock.py": ["curriculum.png"]}


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(EXPECTED))
def test_example_smoke_run_prints_the_curriculum_and_the_final_success(
    script: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
):
    # As `python examples/SCRIPT --smoke`, in this process: a new interpreter would spend seconds importing torch again.
    argv = [str(EXAMPLES / script), "--smoke"]
    if script in ("bc_pointmaze.py", "iql_pointmaze.py"):
        argv += ["--data-dir", str(tmp_path / "datasets")]
    if script in PICTURES:
        argv += ["--out", str(tmp_path / "out")]
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", argv)
    runpy.run_path(argv[0], run_name="__main__")
    stdout = capsys.readouterr().out
    assert "stage horizons" in stdout, stdout
    assert "JSRL done at" in stdout, stdout
    for line in EXPECTED[script]:
        assert line in stdout, f"{script} did not print {line!r}:\n{stdout}"
    for picture in PICTURES.get(script, []):
        assert (tmp_path / "out" / picture).stat().st_size > 0


@pytest.mark.slow
def test_the_readme_example_runs_as_written_and_its_curriculum_reaches_the_last_stage(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
):
    # The README's first Python block, verbatim, in an empty folder: no name it uses may come from elsewhere.
    section = README.read_text().split("## One added line", 1)[1]
    code = re.search(r"^```python\n(.*?)^```$", section, flags=re.MULTILINE | re.DOTALL).group(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__main__"}
    exec(compile(code, str(README), "exec"), namespace)
    curriculum = namespace["model"].jsrl_state["curriculum"]
    assert curriculum["horizons"][-1] == 0
    assert curriculum["stage"] == len(curriculum["horizons"]) - 1, curriculum["stage"]
    assert "(h = 0)" in capsys.readouterr().out
