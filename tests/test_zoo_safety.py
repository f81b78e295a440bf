"""``jsrl-zoo`` runs no code from the files it reads unless ``--trusted``: hyperparameter strings, a run folder's YAML,
``vecnormalize.pkl`` and model zips (``enjoy``, ``train -i``); every shipped hyperparameter string still reads."""

import base64
import glob
import json
import os
import pickle
import sys
import zipfile
from collections import OrderedDict
from pathlib import Path

import pytest
import rl_zoo3
import torch as th
import yaml
from stable_baselines3 import DQN, HerReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
from stable_baselines3.common.vec_env import VecNormalize
from torch import nn

from sb3_jsrl.zoo import hyperparams_dir
from sb3_jsrl.zoo.cli import main
from sb3_jsrl.zoo.literals import evaluate_zoo_string
from sb3_jsrl.zoo.safe_files import load_vec_normalize

ENV = "CartPole-v1"
EVALUATED = ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs", "monitor_kwargs", "normalize")


def test_every_shipped_hyperparameter_string_reads_as_rl_zoo3_evals_it():
    files = sorted(glob.glob(str(hyperparams_dir() / "*.yml")))
    files += sorted(glob.glob(os.path.join(os.path.dirname(rl_zoo3.__file__), "hyperparams", "*.yml")))
    namespace = {"nn": nn, "th": th, "RMSpropTFLike": RMSpropTFLike, "HerReplayBuffer": HerReplayBuffer}
    strings = 0
    for file in files:
        for entry in yaml.safe_load(Path(file).read_text()).values():
            for key in EVALUATED:
                if isinstance(entry.get(key), str):
                    assert evaluate_zoo_string(entry[key], key) == eval(entry[key], namespace), (file, key, entry[key])
                    strings += 1
    assert len(files) > 8 and strings > 200


@pytest.mark.parametrize(
    "text, refused",
    [
        ("__import__('os').system('true')", "__import__"),
        ("dict(net_arch=[64], activation_fn=open)", "the name 'open'"),
        ("nn.Module.__subclasses__()", "__subclasses__"),
        ("dict(**kwargs)", "'**' in dict()"),
        ("os.system", "the name 'os.system'"),
        ("nn.functional", "the name 'nn.functional'"),
        ("[x for x in ()]", "for x in"),
    ],
)
def test_anything_else_is_refused_naming_the_opt_in(text, refused):
    with pytest.raises(ValueError, match=r"policy_kwargs: .* holds .*which jsrl-zoo does not evaluate.*--trusted") as info:
        evaluate_zoo_string(text, "policy_kwargs")
    assert refused in str(info.value)


class _WritesMarker:
    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('ran')",)


def _jsrl_zoo(monkeypatch, *argv: str) -> None:
    monkeypatch.setattr(sys, "argv", ["jsrl-zoo"])
    main(list(argv))


def _config(path: Path, policy_kwargs: str) -> Path:
    entry = {"n_timesteps": 100, "policy": "MlpPolicy", "learning_starts": 10, "buffer_size": 100}
    path.write_text(yaml.safe_dump({ENV: {**entry, "policy_kwargs": policy_kwargs}}))
    return path


def test_train_refuses_a_policy_kwargs_string_that_is_code_unless_trusted(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    config = _config(tmp_path / "evil.yml", f"dict(net_arch=__import__('pathlib').Path({str(marker)!r}).touch())")
    train = ["train", "--algo", "dqn", "--env", ENV, "-conf", str(config), "--eval-freq", "-1", "--seed", "0"]
    with pytest.raises(SystemExit) as exit_info:
        _jsrl_zoo(monkeypatch, *train)
    assert exit_info.value.code == 2
    assert "which jsrl-zoo does not evaluate" in capsys.readouterr().err and not marker.exists()
    _jsrl_zoo(monkeypatch, *train, "--trusted")  # rl_zoo3 evals it: net_arch=None, the default
    assert marker.exists()


def test_a_config_with_a_python_tag_gets_an_error_naming_the_file(tmp_path, monkeypatch, capsys):
    config = tmp_path / "tagged.yml"
    config.write_text(f"{ENV}:\n  n_timesteps: !!python/object/apply:os.getcwd []\n  policy: MlpPolicy\n")
    with pytest.raises(SystemExit):
        _jsrl_zoo(monkeypatch, "train", "--algo", "dqn", "--env", ENV, "-conf", str(config))
    error = capsys.readouterr().err
    assert f"{config} is not a zoo hyperparameter file" in error and "Python tags" in error, error
    assert "Traceback" not in error


def _crafted_model(path: Path, marker: Path) -> None:
    """A real DQN zip whose data also holds a pickled payload that writes ``marker`` when unpickled."""
    DQN("MlpPolicy", ENV, policy_kwargs={"net_arch": [8]}, buffer_size=10, seed=0).save(path)
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    payload = base64.b64encode(pickle.dumps(_WritesMarker(str(marker)))).decode()
    data["payload"] = {":type:": "<class 'object'>", ":serialized:": payload}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


def _run_folder(root: Path, marker: Path, config: dict) -> Path:
    """A run folder as rl_zoo3 writes it: logs/dqn/<env>_1/{<env>.zip, <env>/config.yml, <env>/args.yml}."""
    run = root / "logs" / "dqn" / f"{ENV}_1"
    (run / ENV).mkdir(parents=True)
    _crafted_model(run / f"{ENV}.zip", marker)
    (run / ENV / "config.yml").write_text(yaml.dump(OrderedDict(config)))
    (run / ENV / "args.yml").write_text(yaml.dump(OrderedDict([("env", ENV), ("env_kwargs", None)])))
    return run


def test_enjoy_loads_the_model_and_the_run_folder_without_unpickling(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    config = [("n_timesteps", 100), ("policy", "MlpPolicy"), ("policy_kwargs", "dict(net_arch=[8])"), ("normalize", False)]
    _run_folder(tmp_path, marker, config)
    enjoy = ["enjoy", "--algo", "dqn", "--env", ENV, "-f", "logs", "--exp-id", "1", "--no-render", "-n", "30"]
    _jsrl_zoo(monkeypatch, *enjoy)
    assert not marker.exists()
    assert "Loading logs/dqn/CartPole-v1_1/CartPole-v1.zip" in capsys.readouterr().out
    _jsrl_zoo(monkeypatch, *enjoy, "--trusted")
    assert marker.exists()


def test_enjoy_refuses_a_config_yml_with_a_python_tag(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    run = _run_folder(tmp_path, marker, [("policy", "MlpPolicy")])
    (run / ENV / "config.yml").write_text(f"policy: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(SystemExit):
        _jsrl_zoo(monkeypatch, "enjoy", "--algo", "dqn", "--env", ENV, "-f", "logs", "--exp-id", "1", "--no-render")
    assert "jsrl-zoo reads YAML without Python tags" in capsys.readouterr().err and not marker.exists()


def test_vec_normalize_files_load_without_running_code(tmp_path):
    venv = make_vec_env(ENV, 1)
    saved = VecNormalize(venv, gamma=0.9)
    saved.reset()
    saved.save(tmp_path / "vecnormalize.pkl")
    loaded = load_vec_normalize(tmp_path / "vecnormalize.pkl", make_vec_env(ENV, 1))
    assert loaded.gamma == 0.9 and (loaded.obs_rms.mean == saved.obs_rms.mean).all()
    marker = tmp_path / "ran"
    (tmp_path / "evil.pkl").write_bytes(pickle.dumps(_WritesMarker(str(marker))))
    with pytest.raises(ValueError, match=r"evil.pkl names builtins.exec, which a VecNormalize file never holds"):
        load_vec_normalize(tmp_path / "evil.pkl", venv)
    assert not marker.exists()


def test_train_i_continues_from_a_model_loaded_without_unpickling(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    _crafted_model(tmp_path / "start.zip", marker)
    config = tmp_path / "plain.yml"  # no buffer_size: the continued run keeps the saved one
    config.write_text(yaml.safe_dump({ENV: {"n_timesteps": 100, "policy": "MlpPolicy", "learning_starts": 10}}))
    train = ["train", "--algo", "dqn", "--env", ENV, "-conf", str(config), "--eval-freq", "-1", "--seed", "0"]
    _jsrl_zoo(monkeypatch, *train, "-i", str(tmp_path / "start.zip"), "-n", "50")
    assert not marker.exists()
    model = DQN.load(tmp_path / "logs" / "dqn" / f"{ENV}_1" / f"{ENV}.zip")
    assert model.num_timesteps >= 50 and model.buffer_size == 10  # the saved buffer size, not the acting default of 1
    assert model.policy.q_net.q_net[0].out_features == 8


def test_plot_from_file_which_unpickles_its_input_needs_trusted(tmp_path, monkeypatch, capsys):
    marker = tmp_path / "ran"
    (tmp_path / "results.pkl").write_bytes(pickle.dumps(_WritesMarker(str(marker))))
    with pytest.raises(SystemExit):
        _jsrl_zoo(monkeypatch, "plot_from_file", "-i", str(tmp_path / "results.pkl"))
    assert "unpickles its -i file" in capsys.readouterr().err and not marker.exists()


def test_enjoy_refuses_a_config_yml_naming_a_class_that_is_not_of_its_kind(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    enjoy = ["enjoy", "--algo", "dqn", "--env", ENV, "-f", "logs", "--exp-id", "1", "--no-render", "-n", "10"]
    wrappers = [
        ("env_wrapper", "os.system"),
        ("vec_env_wrapper", "gymnasium.wrappers.TimeLimit"),
        ("env_wrapper", "antigravity.X"),
    ]
    for index, (key, name) in enumerate(wrappers):
        run = _run_folder(tmp_path / str(index), marker, [("policy", "MlpPolicy"), (key, name)])
        monkeypatch.chdir(run.parents[2])
        with pytest.raises(SystemExit):
            _jsrl_zoo(monkeypatch, *enjoy)
        assert f"{key} names {name!r}, which is not a" in capsys.readouterr().err, name
    assert "antigravity" not in sys.modules
    run = _run_folder(
        tmp_path / "good",
        marker,
        [("policy", "MlpPolicy"), ("env_wrapper", [{"gymnasium.wrappers.TimeLimit": {"max_episode_steps": 5}}])],
    )
    monkeypatch.chdir(run.parents[2])
    _jsrl_zoo(monkeypatch, *enjoy)
    assert "Episode Length 5" in capsys.readouterr().out and not marker.exists()


def test_every_class_a_shipped_hyperparameter_file_names_is_accepted():
    from sb3_jsrl.zoo.safe_files import check_named_classes

    for file in sorted(glob.glob(str(hyperparams_dir() / "*.yml"))):
        for entry in yaml.safe_load(Path(file).read_text()).values():
            check_named_classes(entry, file)
    with pytest.raises(ValueError, match=r"policy names 'os.system', which is not a BasePolicy class"):
        check_named_classes({"policy": "os.system"}, "my.yml")


def test_train_refuses_a_callback_that_is_a_function(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    config = tmp_path / "callback.yml"
    config.write_text(yaml.safe_dump({ENV: {"n_timesteps": 100, "policy": "MlpPolicy", "callback": [{"os.system": {}}]}}))
    with pytest.raises(SystemExit):
        _jsrl_zoo(monkeypatch, "train", "--algo", "dqn", "--env", ENV, "-conf", str(config), "--eval-freq", "-1")
    assert "callback names 'os.system', which is not a BaseCallback class" in capsys.readouterr().err


def test_a_guide_spec_in_a_file_cannot_opt_in_to_trust_itself(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    _crafted_model(tmp_path / "guide.zip", marker)
    wrapper = [{"sb3_jsrl.JSRLVecEnvWrapper": {"guide": f"DQN:{tmp_path / 'guide.zip'}?trusted=True", "horizon": 5}}]
    config = tmp_path / "guided.yml"
    config.write_text(yaml.safe_dump({ENV: {"n_timesteps": 50, "policy": "MlpPolicy", "vec_env_wrapper": wrapper}}))
    train = ["train", "--algo", "dqn", "--env", ENV, "-conf", str(config), "--eval-freq", "-1", "--seed", "0"]
    with pytest.raises(SystemExit):
        _jsrl_zoo(monkeypatch, *train)
    assert "gives trusted=True itself, which is refused here" in capsys.readouterr().err and not marker.exists()
    _jsrl_zoo(monkeypatch, *train, "--trusted")
    assert marker.exists()
