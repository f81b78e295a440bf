"""Running ``jsrl-zoo train`` on a small config, as a user would, in a fresh process."""

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def train_in_zoo(tmp_path: Path, algo: str, env_id: str, config: str) -> Path:
    """
    :param tmp_path: the working directory of the run (the config and the zoo's ``logs/`` go there)
    :param algo: the zoo's ``--algo``
    :param env_id: the zoo's ``--env``
    :param config: the yml text of the run's hyperparameters
    :return: the saved model's path
    """
    (tmp_path / f"{algo}.yml").write_text(config)
    env = {**os.environ, "PYTHONPATH": f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    arguments = ["-m", "sb3_jsrl.zoo", "train", "--algo", algo, "--env", env_id, "-conf", f"{algo}.yml"]
    arguments += ["--seed", "0", "--num-threads", "1", "--eval-freq", "-1"]
    completed = subprocess.run(
        [sys.executable, *arguments], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert completed.returncode == 0, completed.stderr[-3000:]
    return tmp_path / "logs" / algo / f"{env_id.replace('/', '-')}_1" / f"{env_id.replace('/', '-')}.zip"
