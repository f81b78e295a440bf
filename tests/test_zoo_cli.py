"""
``jsrl-zoo`` and stock ``rl_zoo3`` in subprocesses, a few hundred steps each on the combination lock: saved model,
config and ``jsrl/`` log keys, ``enjoy``, ``-optimize`` and continuing with ``-i`` (the packaged configs in a built
wheel: test_packaging.py).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rl_zoo3", reason='needs the "zoo" extra: pip install -e ".[zoo]"')

import yaml
from stable_baselines3 import DQN

from sb3_jsrl.zoo import default_config

# Each test runs the zoo in subprocesses: tens of seconds each. One xdist worker runs them all, so the module's
# ``trained`` run is made once, not once per worker.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("zoo_cli")]

REPO_ROOT = Path(__file__).resolve().parent.parent
LOCK_ID = "sb3_jsrl/CombinationLock-v0"
LOCK_NAME = "sb3_jsrl-CombinationLock-v0"  # the zoo's folder name for the id
JSRL_LOG_KEYS = ("jsrl/", "horizon", "stage", "guide_fraction", "eval_mean", "statistic", "target")
STOCK = ["-conf", str(REPO_ROOT / "hyperparams" / "dqn_jsrl.yml"), "-n", "600", "--eval-freq", "-1"]
OPTIMIZE = [
    "--n-trials",
    "2",
    "--n-evaluations",
    "1",
    "-n",
    "300",
    "--no-optim-plots",
    "--sampler",
    "random",
    "--pruner",
    "none",
]
FAST = ["--seed", "0", "--num-threads", "1", "--eval-episodes", "2", "-params", "learning_starts:100"]


def run(args: list[str], cwd: Path) -> str:
    """Run a command with this checkout importable; fail with its output when it fails."""
    env = {**os.environ, "PYTHONPATH": f"{REPO_ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    completed = subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=240)
    if completed.returncode != 0:
        pytest.fail(f"{args} exited with {completed.returncode}:\n{completed.stdout[-3000:]}\n{completed.stderr[-3000:]}")
    return completed.stdout


def jsrl_zoo(args: list[str], cwd: Path) -> str:
    return run(["-m", "sb3_jsrl.zoo", *args], cwd)


def assert_jsrl_run(stdout: str, run_dir: Path) -> DQN:
    """The saved model carries the curriculum, the config the JSRL keys, the log the jsrl/ keys."""
    for key in JSRL_LOG_KEYS:
        assert key in stdout, key
    model = DQN.load(run_dir / f"{LOCK_NAME}.zip")
    assert model.jsrl_state["strategy"] == "curriculum"
    assert len(model.jsrl_state["curriculum"]["evaluations"]) > 0
    config = yaml.load((run_dir / LOCK_NAME / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert next(iter(config["vec_env_wrapper"][0])) == "sb3_jsrl.JSRLVecEnvWrapper"
    assert next(iter(config["callback"][0])) == "sb3_jsrl.zoo.ZooJSRLCallback"
    return model


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, str]:
    """One short jsrl-zoo run with the packaged dqn_jsrl.yml (no -conf given)."""
    workdir = tmp_path_factory.mktemp("zoo")
    stdout = jsrl_zoo(["train", "--algo", "dqn_jsrl", "--env", LOCK_ID, "-n", "600", "--eval-freq", "300", *FAST], workdir)
    return workdir, stdout


def test_jsrl_zoo_train_uses_the_packaged_config(trained):
    workdir, stdout = trained
    run_dir = workdir / "logs" / "dqn_jsrl" / f"{LOCK_NAME}_1"
    assert_jsrl_run(stdout, run_dir)
    args = yaml.load((run_dir / LOCK_NAME / "args.yml").read_text(), Loader=yaml.UnsafeLoader)
    assert Path(args["conf_file"]) == default_config("dqn_jsrl")
    # The zoo's own evaluation ran too, on an env with the same wrapper stack (horizon 0: the learner alone).
    assert (run_dir / "best_model.zip").is_file() and (run_dir / "evaluations.npz").is_file()


def test_jsrl_zoo_enjoy_replays_the_trained_model(trained):
    workdir, _ = trained
    stdout = jsrl_zoo(
        ["enjoy", "--algo", "dqn_jsrl", "--env", LOCK_ID, "-f", "logs", "--exp-id", "1", "--no-render", "-n", "60"], workdir
    )
    assert "Mean reward" in stdout and stdout.count("Episode Reward") == 5


def test_continuing_with_i_resumes_the_curriculum(trained):
    """A custom -conf whose guide is the first run's model, by a path relative to the working directory."""
    workdir, _ = trained
    guide_path = f"logs/dqn_jsrl/{LOCK_NAME}_1/{LOCK_NAME}.zip"
    config = {
        LOCK_ID: {
            "n_timesteps": 600,
            "policy": "MlpPolicy",
            "env_kwargs": {"horizon": 12},
            "policy_kwargs": "dict(net_arch=[16])",
            "vec_env_wrapper": [{"sb3_jsrl.JSRLVecEnvWrapper": {"guide": f"DQN:{guide_path}"}}],
            # threshold -1: every evaluation masters its stage, so the stage is a count of evaluations.
            "callback": [
                {
                    "sb3_jsrl.zoo.ZooJSRLCallback": {
                        "max_horizon": 12,
                        "n_stages": 12,
                        "eval_freq": 100,
                        "n_eval_episodes": 1,
                        "window": 1,
                        "threshold": -1.0,
                        "verbose": 1,
                    }
                }
            ],
        }
    }
    (workdir / "resume.yml").write_text(yaml.safe_dump(config))
    common = ["train", "--algo", "dqn_jsrl", "--env", LOCK_ID, "-conf", "resume.yml", "--eval-freq", "-1", *FAST]
    first = jsrl_zoo([*common, "-n", "600"], workdir)
    first_dir = workdir / "logs" / "dqn_jsrl" / f"{LOCK_NAME}_2"
    assert assert_jsrl_run(first, first_dir).jsrl_state["curriculum"]["stage"] == 6
    second = jsrl_zoo([*common, "-n", "200", "-i", str(first_dir / f"{LOCK_NAME}.zip")], workdir)
    # Stage 6 of horizons 11, 10, ..., 0 is h = 5: the continued run starts there, not at h = 11.
    assert "JSRL 100 steps: stage 6 (h = 5)" in second
    resumed = assert_jsrl_run(second, workdir / "logs" / "dqn_jsrl" / f"{LOCK_NAME}_3")
    assert resumed.jsrl_state["curriculum"]["stage"] == 8


def test_stock_rl_zoo3_trains_with_the_jsrl_callback(tmp_path):
    stdout = run(
        ["-m", "rl_zoo3.cli", "train", "--algo", "dqn", "--env", LOCK_ID, "--gym-packages", "sb3_jsrl", *STOCK, *FAST],
        tmp_path,
    )
    assert_jsrl_run(stdout, tmp_path / "logs" / "dqn" / f"{LOCK_NAME}_1")


def test_jsrl_zoo_optimize_samples_the_base_algorithm(tmp_path):
    jsrl_zoo(
        ["train", "--algo", "dqn_jsrl", "--env", LOCK_ID, "-optimize", *OPTIMIZE, *FAST],
        tmp_path,
    )
    reports = list((tmp_path / "logs" / "dqn_jsrl").glob("report_*.csv"))
    assert len(reports) == 1
    assert reports[0].read_text().count("COMPLETE") == 2
