"""Files that declare sizes (a BC file's ``net_arch``, an SB3 zip's ``policy_kwargs``) are checked against the shapes
of the weights they store before any network is built: a few bytes cannot make loading allocate a large network."""

import json
import subprocess
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from torch import nn

from sb3_jsrl.bc import BCGuide, BCNetwork
from sb3_jsrl.bc.guide import class_path, weights_digest
from sb3_jsrl.common.model_loading import load_model

# 2 x 6000 x 6000 float32 weights: 288 MB for the BC network, twice that for DQN's network and its target.
HUGE = [6000, 6000]
MEASURE = """
import resource, sys
import gymnasium as gym
from stable_baselines3 import DQN
from sb3_jsrl.bc import BCGuide
from sb3_jsrl.common.model_loading import load_model
env = gym.make("CartPole-v1")
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:
    {load}
except ValueError as error:
    print(error)
print((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) // 1024)
"""


def _peak_megabytes_of(load: str) -> tuple[str, int]:
    """:return: the error message of ``load`` run in a fresh process, and how much its peak memory grew (MB)"""
    completed = subprocess.run(
        [sys.executable, "-c", MEASURE.format(load=load)], capture_output=True, text=True, timeout=120, check=True
    )
    *message, growth = completed.stdout.strip().splitlines()
    return "\n".join(message), int(growth)


def _bc_file(path, net_arch) -> None:
    """A real 4 -> 16 -> 2 guide whose metadata declares ``net_arch``, its digest recomputed (a crafted file)."""
    th.manual_seed(0)
    box = spaces.Box(-1.0, 1.0, (4,), np.float32)
    network = BCNetwork(box, spaces.Box(-1.0, 1.0, (2,), np.float32), net_arch=[16])
    architecture = {
        "net_arch": [16],
        "features_extractor_class": class_path(type(network.features_extractor)),
        "features_extractor_kwargs": {},
        "activation_fn": class_path(nn.ReLU),
    }
    BCGuide(network, architecture).save(path)
    payload = th.load(path, weights_only=True)
    metadata = json.loads(payload["metadata"])
    metadata.pop("sha256")
    metadata["architecture"]["net_arch"] = net_arch
    metadata["sha256"] = weights_digest(metadata, payload["state_dict"])
    payload["metadata"] = json.dumps(metadata)
    th.save(payload, path)


def _dqn_zip(path, net_arch) -> None:
    DQN("MlpPolicy", "CartPole-v1", policy_kwargs={"net_arch": [8]}, buffer_size=10).save(path)
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(members["data"])
    data["policy_kwargs"]["net_arch"] = net_arch
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)


@pytest.mark.slow  # two fresh processes importing SB3
def test_a_small_file_declaring_a_huge_network_is_refused_without_allocating_it(tmp_path):
    _bc_file(tmp_path / "guide.pt", HUGE)
    _dqn_zip(tmp_path / "model.zip", HUGE)
    assert (tmp_path / "guide.pt").stat().st_size < 10_000 and (tmp_path / "model.zip").stat().st_size < 30_000
    for load, name in (
        (f"BCGuide.load({str(tmp_path / 'guide.pt')!r})", "net_arch[0] = 6000"),
        (f"load_model(DQN, {str(tmp_path / 'model.zip')!r}, env=env)", "net_arch[0] = 6000"),
    ):
        message, growth = _peak_megabytes_of(load)
        assert f"declares {name}, but its largest stored tensor dimension is" in message, message
        assert growth < 50, f"{load} grew the peak memory by {growth} MB"


def test_declared_shapes_that_pass_the_bounds_are_compared_on_the_meta_device(tmp_path):
    _bc_file(tmp_path / "guide.pt", [16, 16])
    with pytest.raises(ValueError, match=r"guide.pt: the weights do not fit the network its metadata describes .*missing"):
        BCGuide.load(tmp_path / "guide.pt")
    _bc_file(tmp_path / "guide.pt", [8])
    with pytest.raises(ValueError, match=r"size mismatch for action_net.0.weight: declared \(8, 4\), stored \(16, 4\)"):
        BCGuide.load(tmp_path / "guide.pt")
    _dqn_zip(tmp_path / "model.zip", [4])
    with pytest.raises(ValueError, match=r"model.zip: the weights do not fit a DQN DQNPolicy .*size mismatch"):
        load_model(DQN, tmp_path / "model.zip", env=gym.make("CartPole-v1"))


def test_bad_learning_rates_and_fields_sb3_never_saves_are_refused(tmp_path):
    env = gym.make("CartPole-v1")
    path = tmp_path / "model.zip"
    _dqn_zip(path, [8])
    load_model(DQN, path, env=env)
    for field, value, message in (
        ("learning_rate", "fast", r"learning_rate 'fast', expected a finite number >= 0"),
        ("learning_rate", -1.0, r"learning_rate -1.0, expected a finite number >= 0"),
        ("device", "tpu:9", r"its data holds \['device'\], which SB3's save never writes"),
    ):
        with zipfile.ZipFile(path) as archive:
            members = {name: archive.read(name) for name in archive.namelist()}
        data = json.loads(members["data"])
        data.pop("device", None)
        data["learning_rate"] = 1e-4
        data[field] = value
        members["data"] = json.dumps(data).encode()
        with zipfile.ZipFile(path, "w") as archive:
            for name, content in members.items():
                archive.writestr(name, content)
        with pytest.raises(ValueError, match=message):
            load_model(DQN, path, env=env)


def test_the_meta_build_matches_every_supported_policy(tmp_path):
    """The meta-device probe builds what SB3 builds: the loading tests in test_model_loading.py cover every algorithm
    and policy; here the probe alone, on an extractor that runs a forward pass to size itself (NatureCNN)."""
    from sb3_jsrl.common.declared_sizes import on_meta_device

    image = spaces.Box(0, 255, (36, 36, 1), np.uint8)
    declared = on_meta_device(lambda: BCNetwork(image, spaces.Discrete(3), net_arch=[8]))
    real = BCNetwork(image, spaces.Discrete(3), net_arch=[8])
    assert {key: value.shape for key, value in declared.state_dict().items()} == {
        key: value.shape for key, value in real.state_dict().items()
    }
    assert all(value.is_meta for value in declared.state_dict().values())


def test_integers_that_size_no_tensor_are_not_bounded():
    from sb3_jsrl.common.declared_sizes import check_declared_sizes

    weights = {"layer.weight": th.zeros(8, 4)}
    check_declared_sizes({"net_arch": [8], "renorm_warmup_steps": 100_000, "optimizer_kwargs": {"foreach": 1}}, weights, "f")
    for declared, name in (
        ({"net_arch": {"pi": [8], "qf": [9]}}, r"net_arch\['qf'\]\[0\] = 9"),
        ({"features_extractor_kwargs": {"cnn_output_dim": 512}}, r"features_extractor_kwargs\['cnn_output_dim'\] = 512"),
        ({"n_critics": 10}, "n_critics = 10"),
        ({"net_arch": [1] * 9}, r"len\(net_arch\) = 9"),
    ):
        with pytest.raises(ValueError, match=rf"f declares {name}, but its largest stored tensor dimension is 8"):
            check_declared_sizes(declared, weights, "f")
