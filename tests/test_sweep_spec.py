import copy
import textwrap
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("yaml", reason='needs the "sweep" extra: pip install -e ".[sweep]"')

import yaml

from sb3_jsrl.sweep import load_spec, spec_from_dict

REPO = Path(__file__).resolve().parents[1]

SPEC: dict[str, Any] = {
    "name": "lock",
    "budget": 300,
    "eval": {"freq": 100, "episodes": 2},
    "seeds": [0, 1],
    "tasks": {"lock4": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}}},
    "methods": {
        "dqn": {"algo": "dqn", "hyperparams": {"learning_starts": 50}},
        "jsrl": {"algo": "DQN", "jsrl": {"guide": "combination_lock?epsilon=0.1", "eval_freq": 100}},
    },
}


def test_the_issue_example_loads_and_resolves_each_cell():
    spec = load_spec(REPO / "experiments" / "lock.yml")
    assert len(spec.cells()) == 15
    config = spec.trial_config("lock12", "jsrl_random", 3)
    assert config["algo"] == "dqn" and config["seed"] == 3 and config["budget"] == 30000
    assert config["jsrl"] == {"guide": "combination_lock?epsilon=0.1&seed=3", "strategy": "random"}
    assert config["env_kwargs"] == {"horizon": 12}
    assert spec.trial_config("lock12", "dqn", 0)["jsrl"] is None
    assert spec.base_of("jsrl") == "dqn" and spec.base_of("dqn") is None


def test_every_experiment_file_loads():
    for path in sorted((REPO / "experiments").glob("*.yml")):
        assert load_spec(path).cells(), path


def test_a_task_supplies_the_guide_and_the_method_overrides_it():
    raw = copy.deepcopy(SPEC)
    raw["tasks"]["lock4"]["jsrl"] = {"guide": "combination_lock?epsilon=0.5", "n_stages": 4}
    raw["methods"]["plain"] = {"algo": "dqn", "jsrl": {"strategy": "random"}}
    spec = spec_from_dict(raw)
    assert spec.trial_config("lock4", "plain", 0)["jsrl"] == {
        "guide": "combination_lock?epsilon=0.5",
        "n_stages": 4,
        "strategy": "random",
    }
    assert spec.trial_config("lock4", "jsrl", 0)["jsrl"]["guide"] == "combination_lock?epsilon=0.1"
    # Two methods without JSRL on DQN: no single base, unless named.
    assert spec.base_of("jsrl") == "dqn"
    raw["methods"]["dqn2"] = {"algo": "dqn"}
    assert spec_from_dict(raw).base_of("jsrl") is None
    raw["methods"]["jsrl"]["base"] = "dqn2"
    assert spec_from_dict(raw).base_of("jsrl") == "dqn2"


def test_a_seed_placeholder_in_env_kwargs_draws_the_lock_per_seed():
    spec = load_spec(REPO / "experiments" / "lock_theorem.yml")
    kwargs = {seed: spec.trial_config("lock8", "dqn_theorem", seed)["env_kwargs"] for seed in (0, 3)}
    assert kwargs == {0: {"horizon": 8, "combination_seed": 0}, 3: {"horizon": 8, "combination_seed": 3}}
    assert spec.trial_config("lock8", "dqn_theorem", 3)["policy"] == "ZeroQUniformTieMlpPolicy"
    raw = copy.deepcopy(SPEC)
    raw["tasks"]["lock4"]["env_kwargs"]["label"] = "{nothing}"
    with pytest.raises(ValueError, match=r"env_kwargs.*names \{nothing\}"):
        spec_from_dict(raw)


def test_a_task_fills_its_vars_into_every_method():
    raw = copy.deepcopy(SPEC)
    raw["tasks"] = {
        size: {"env": "sb3_jsrl/PointMaze-v0", "vars": {"dataset": f"jsrl/pointmaze-medium/noisy-{size}-v0"}}
        for size in ("1k", "10k")
    }
    raw["methods"] = {
        "iql": {
            "algo": "iql",
            "hyperparams": {"offline_dataset": "{dataset}", "offline_fraction": 0.25},
            "offline_pretrain": {"dataset": "{dataset}", "gradient_steps": 10},
        },
        "jsrl": {
            "algo": "iql",
            "hyperparams": {"offline_dataset": "{dataset}"},
            "jsrl": {"guide": "iql:guides/{task}_{seed}.zip"},
        },
    }
    spec = spec_from_dict(raw)
    config = spec.trial_config("10k", "iql", 1)
    assert config["hyperparams"] == {"offline_dataset": "jsrl/pointmaze-medium/noisy-10k-v0", "offline_fraction": 0.25}
    assert config["offline_pretrain"]["dataset"] == "jsrl/pointmaze-medium/noisy-10k-v0"
    assert spec.trial_config("1k", "jsrl", 1)["jsrl"]["guide"] == "iql:guides/1k_1.zip"
    assert spec.methods["iql"]["hyperparams"]["offline_dataset"] == "{dataset}"  # the spec itself is unchanged


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda s: s.pop("budget"), "needs 'budget'"),
        (lambda s: s.update(budget=0), "budget must be a positive"),
        (lambda s: s.update(seeds=[0, 0]), "must not repeat"),
        (lambda s: s.update(extra=1), "unknown keys"),
        (lambda s: s["methods"]["dqn"].update(algo="dqnn"), "Unknown algorithm"),
        (lambda s: s["methods"]["dqn"]["hyperparams"].update(learning_strats=5), "learning_strats"),
        (lambda s: s["methods"]["dqn"]["hyperparams"].update(seed=5), "seed"),
        (lambda s: s["methods"]["jsrl"]["jsrl"].update(eval_frequency=5), "eval_frequency"),
        (lambda s: s["methods"]["jsrl"]["jsrl"].pop("guide"), "has no guide"),
        (lambda s: s["tasks"]["lock4"].pop("env"), "needs env"),
        (lambda s: s["tasks"].update({"a/b": {"env": "CartPole-v1"}}), "folder name"),
        (lambda s: s["methods"]["jsrl"].update(base="jsrl"), "base must name a method without jsrl"),
        (lambda s: s.update(resources={"cpu": 0}), "resources.cpu"),
        (lambda s: s.update(trial_kind="sleep"), "trial_kind"),
        (lambda s: s["eval"].update(stop_at_success=1.5), "stop_at_success"),
        (lambda s: s["methods"]["dqn"].update(offline_pretrain={"dataset": "d"}), "only iql has it"),
        (lambda s: s["methods"]["dqn"].update(algo="qrdqn", policy="ZeroQHeadMlpPolicy"), "not one for qrdqn"),
        (lambda s: s["methods"]["jsrl"]["jsrl"].update(guide="bc:{guide_path}"), r"names \{guide_path\}"),
        (lambda s: s["tasks"]["lock4"].update(vars={"seed": "1"}), "other than seed and task"),
        (lambda s: s["tasks"]["lock4"].update(vars={"steps": 5}), "must be a string"),
    ],
)
def test_bad_specs_are_refused_with_the_reason(change, message):
    raw = copy.deepcopy(SPEC)
    change(raw)
    with pytest.raises((ValueError, TypeError), match=message):
        spec = spec_from_dict(raw)
        spec.trial_config("lock4", "jsrl", 0)


def test_a_zoo_entry_becomes_the_method(tmp_path: Path):
    spec_file = tmp_path / "spec.yml"
    spec_file.write_text(textwrap.dedent(f"""
            name: zoo
            budget: 500
            eval: {{freq: 250, episodes: 2}}
            seeds: [0]
            tasks:
              lock: {{env: sb3_jsrl/CombinationLock-v0, env_kwargs: {{horizon: 6}}}}
            methods:
              zoo_jsrl: {{zoo: {REPO / "hyperparams" / "dqn_jsrl.yml"}, hyperparams: {{learning_starts: 100}}}}
            """))
    config = load_spec(spec_file).trial_config("lock", "zoo_jsrl", 0)
    assert config["algo"] == "dqn"
    assert config["hyperparams"]["policy_kwargs"] == {"net_arch": [64, 64]}
    assert config["hyperparams"]["learning_starts"] == 100  # the method's own keys win over the zoo's
    assert "n_timesteps" not in config["hyperparams"] and "vec_env_wrapper" not in config["hyperparams"]
    assert config["env_kwargs"] == {"horizon": 6, "n_actions": 4, "combination_seed": 0}
    assert config["jsrl"]["guide"] == "combination_lock?epsilon=0.05&seed=0" and config["jsrl"]["n_stages"] == 12
    raw = yaml.safe_load(spec_file.read_text())
    raw["methods"]["zoo_base"] = {"zoo": raw["methods"]["zoo_jsrl"]["zoo"], "jsrl": None}
    spec = spec_from_dict(raw)
    assert spec.trial_config("lock", "zoo_base", 0)["jsrl"] is None and spec.base_of("zoo_jsrl") == "zoo_base"


def test_zoo_code_strings_are_not_run(tmp_path: Path):
    zoo = tmp_path / "dqn_x.yml"
    zoo.write_text("CartPole-v1:\n  policy_kwargs: \"dict(activation_fn=__import__('os').getcwd())\"\n")
    raw = {**copy.deepcopy(SPEC), "tasks": {"pole": {"env": "CartPole-v1"}}, "methods": {"m": {"zoo": str(zoo)}}}
    with pytest.raises(ValueError, match="code is never run"):
        spec_from_dict(raw)
