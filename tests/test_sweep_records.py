"""The sweep's records: results checked against their folders and the spec, config hashes, claims from the future,
guide digests, curricula (curricula.csv and the stage table), curves told apart and profiles that say why not."""

import csv
import hashlib
import json
import os
import shutil
import time
from pathlib import Path

import pytest
import yaml

from sb3_jsrl.cli import main
from sb3_jsrl.sweep import execute_trial, open_storage, read_result, run_sweep, spec_from_dict, trial_dir, trial_key
from sb3_jsrl.sweep.curricula import CURRICULA_COLUMNS
from sb3_jsrl.sweep.report import curves_figure, load_scores, write_report
from sb3_jsrl.sweep.runner import record_spec
from sb3_jsrl.sweep.spec import config_hash
from sb3_jsrl.sweep.storage import CLAIM, STALE_CLAIM_SECONDS, acquire_claim

TINY = {"learning_starts": 50, "policy_kwargs": {"net_arch": [8]}}
GUIDE = {"guide": "combination_lock?epsilon=0.1&seed={seed}", "eval_freq": 100, "n_eval_episodes": 2, "n_guide_episodes": 2}
LOCK4 = {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}}


def tiny_raw(**changes):
    raw = {
        "name": "tiny",
        "budget": 250,
        "eval": {"freq": 100, "episodes": 2},
        "seeds": [0, 1, 2],
        "tasks": {"lock4": LOCK4},
        "methods": {"dqn": {"algo": "dqn", "hyperparams": TINY}, "jsrl": {"algo": "dqn", "hyperparams": TINY, "jsrl": GUIDE}},
    }
    raw.update(changes)
    return raw


def write_result(storage: Path, spec, task: str, method: str, seed: int, curve: list, **fields) -> Path:
    """A result.json as a trial writes it (its config from ``spec``), with ``fields`` changed; :return: its path"""
    config = spec.trial_config(task, method, seed)
    result = {"complete": True, "task": task, "method": method, "seed": seed, "curve": curve, "config": config}
    result.update({"config_sha256": config_hash(config), **fields})
    path = Path(trial_dir(storage, task, method, seed)) / "result.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result))
    return path


def test_the_report_checks_every_result_against_its_folder_and_the_spec_and_names_each_refused_file(tmp_path: Path, capsys):
    spec = spec_from_dict(tiny_raw(seeds=[0, 1, 2, 3, 4]))
    record_spec(spec, open_storage(tmp_path))
    for seed, final in enumerate([0.2, 0.25, 0.3]):
        write_result(tmp_path, spec, "lock4", "dqn", seed, [[100, 0.0, 0.0], [200, final, None]])
    trials = tmp_path / "trials" / "lock4" / "dqn"
    # A copy of seed 0's result in seed 3's folder: without the check, an extra seed of 0.2.
    (trials / "seed_3").mkdir()
    shutil.copy(trials / "seed_0" / "result.json", trials / "seed_3" / "result.json")
    bad = {
        "nan": write_result(tmp_path, spec, "lock4", "jsrl", 0, [[100, float("nan"), 0.0], [200, 0.5, 0.5]]),
        "inf": write_result(tmp_path, spec, "lock4", "jsrl", 1, [[100, 0.1, 0.0], [200, float("inf"), 0.5]]),
        "rate": write_result(tmp_path, spec, "lock4", "jsrl", 2, [[100, 0.1, 1.5]]),
        "budget": write_result(tmp_path, spec_from_dict(tiny_raw(budget=100)), "lock4", "jsrl", 3, [[100, 0.1, 0.0]]),
        "edited": write_result(tmp_path, spec, "lock4", "jsrl", 4, [[100, 0.1, 0.0]], config_sha256="0" * 64),
    }
    (trials / "seed_01").mkdir()  # a second folder of seed 1
    shutil.copy(trials / "seed_1" / "result.json", trials / "seed_01" / "result.json")
    (trials / "seed_4").mkdir()
    (trials / "seed_4" / "result.json").write_text('{"complete": tr')
    report = write_report(tmp_path, reps=100)
    for path, reason in [
        (
            trials / "seed_3" / "result.json",
            "says task 'lock4', method 'dqn', seed 0, but lies in the folder of task 'lock4', " "method 'dqn', seed 3",
        ),
        (trials / "seed_01" / "result.json", "not in a trial folder"),
        (trials / "seed_4" / "result.json", "not valid JSON"),
        (bad["nan"], "curve point 0 (timestep 100) has mean_return nan: expected a finite number"),
        (bad["inf"], "curve point 1 (timestep 200) has mean_return inf"),
        (bad["rate"], "curve point 0 (timestep 100) has success_rate 1.5: expected null or in [0, 1]"),
        (bad["budget"], "ran with other settings than the spec's: budget: 100 -> 250 (recorded -> spec)"),
        (bad["edited"], "its config_sha256 is not the hash of its config"),
    ]:
        assert f"- `{path}`: {reason}" in report, reason
    assert "Refused (8 files, left out of this report; `--strict` makes this an error):" in report
    assert "| dqn | 3 | 0.25 [0.2, 0.3] |" in report  # the grid's three seeds, not the copy as a fourth
    assert "| jsrl | 0 | - |" in report and "3/10 trials complete" in report
    assert len((tmp_path / "scores.csv").read_text().splitlines()) == 1 + 6
    with pytest.warns(UserWarning, match="8 refused"):
        assert set(load_scores(tmp_path)["seed"]) == {0, 1, 2}
    # --strict: an error naming the files, and nothing written.
    (tmp_path / "report.md").unlink()
    capsys.readouterr()
    assert main(["sweep", "report", str(tmp_path), "--reps", "100", "--strict"]) == 2
    error = capsys.readouterr().err
    assert "--strict: 8 files of" in error and f"{trials / 'seed_3' / 'result.json'}: says task" in error
    assert not (tmp_path / "report.md").exists()


def test_sweep_report_errors_name_their_file(tmp_path: Path, capsys):
    spec = spec_from_dict(tiny_raw())
    record_spec(spec, open_storage(tmp_path))
    earlier = tmp_path / "earlier.csv"
    for content, message in [
        ("", f"--earlier {earlier}: cannot be read as a sweep report's scores.csv"),
        ("task,method,seed,timestep,mean_return,success_rate\nlock4,dqn,0,100,inf,0.0\n", f"{earlier}, line 2: mean_return"),
        ("task,method,seed,timestep,mean_return,success_rate\nlock4,dqn,x,100,0.5,\n", f"{earlier}, line 2: seed 'x'"),
        (
            "task,method,seed,timestep,mean_return,success_rate\nlock4,dqn,0,100,0.5,\nlock4,dqn,0,100,0.6,\n",
            f"{earlier}, line 3: (lock4, dqn, seed 0, timestep 100) is on an earlier line too",
        ),
    ]:
        earlier.write_text(content)
        with pytest.raises(ValueError) as raised:
            write_report(tmp_path, reps=50, earlier=[earlier])
        assert message in str(raised.value)
    with pytest.raises(ValueError, match="cannot be read"):
        write_report(tmp_path, reps=50, earlier=[tmp_path / "missing.csv"])
    sweep = tmp_path / "sweep.json"
    valid = json.loads(sweep.read_text())
    for content, message in [
        ('{"name": "tiny"', f"{sweep} is not valid JSON"),
        ('{"name": "tiny"}', f"{sweep} is not a sweep's record: it has ['name']"),
        (json.dumps({**valid, "spec": {"name": "tiny"}}), f"{sweep}: its spec record has ['name']"),
    ]:
        sweep.write_text(content)
        assert main(["sweep", "report", str(tmp_path)]) == 2
        assert message in capsys.readouterr().err


@pytest.mark.slow  # 12-18 s at a load average of 12 on 2 cores
def test_a_finished_trial_of_another_config_is_not_done_and_the_run_says_what_changed(tmp_path: Path, capsys):
    """A spec edited under the same name and storage: its old trials are refused, not reused, until one of the three ways."""
    storage, spec_file = tmp_path / "runs", tmp_path / "spec.yml"
    spec_file.write_text(yaml.safe_dump(tiny_raw(budget=100, seeds=[0])))
    trial = ["sweep", "trial", str(spec_file), "--task", "lock4", "--method", "dqn", "--seed", "0", "--storage", str(storage)]
    assert main(trial) == 0
    result = read_result(storage, trial_key("lock4", "dqn", 0))
    assert result["config_sha256"] == config_hash(result["config"]) and result["guide"] is None
    # A scheduling setting is no change: the result stands.
    spec_file.write_text(yaml.safe_dump(tiny_raw(budget=100, seeds=[0], resources={"cpu": 2})))
    assert main(trial) == 0 and "is finished already" in capsys.readouterr().out
    edited = tiny_raw(budget=150, seeds=[0], tasks={"lock4": {**LOCK4, "env_kwargs": {"horizon": 5}}})
    spec_file.write_text(yaml.safe_dump(edited))
    for command in (trial, ["sweep", "run", str(spec_file), "--storage", str(storage), "--quiet"]):
        assert main(command) == 2
        error = capsys.readouterr().err
        assert "holds 1 finished trial that ran with other settings than the spec's (not counted as done)" in error
        assert "lock4/dqn/seed_0: budget: 100 -> 150; env_kwargs.horizon: 4 -> 5 (recorded -> spec)." in error
        assert "a new storage (--storage NEW)" in error and "--rerun-changed)" in error and "or restore the settings" in error
    assert json.loads((storage / "sweep.json").read_text())["budget"] == 100  # the record of what ran is kept
    with pytest.raises(ValueError, match="budget: 100 -> 150"):
        run_sweep(spec_from_dict(edited), storage, quiet=True)  # refused before Ray starts
    assert main([*trial, "--rerun-changed"]) == 0
    result = read_result(storage, trial_key("lock4", "dqn", 0))
    assert result["config"]["budget"] == 150 and 150 <= result["curve"][-1][0] < 160
    assert "budget 150 environment steps" in write_report(storage, reps=50)


def test_a_claim_from_the_future_goes_stale_after_the_heartbeat_timeout(tmp_path: Path):
    storage, key = open_storage(tmp_path), trial_key("lock4", "dqn", 0)
    path = Path(storage.path(key)) / CLAIM
    assert acquire_claim(storage, key, "first")
    soon = time.time() + 10  # a clock a little ahead: still held
    os.utime(path, (soon, soon))
    assert not acquire_claim(storage, key, "second")
    later = time.time() + STALE_CLAIM_SECONDS + 3600  # without the fix: held for an hour and two minutes more
    os.utime(path, (later, later))
    assert acquire_claim(storage, key, "second")
    assert json.loads(path.read_text())["owner"] == "second"


@pytest.mark.slow  # 12-18 s at a load average of 12 on 2 cores
def test_a_jsrl_trial_records_its_guide_files_digest_and_its_curriculum_for_the_report(tmp_path: Path):
    import gymnasium as gym
    from stable_baselines3 import DQN

    guide_file = tmp_path / "guide.zip"
    lock = gym.make(LOCK4["env"], **LOCK4["env_kwargs"])
    DQN("MlpPolicy", lock, policy_kwargs={"net_arch": [8]}, seed=0).save(guide_file)
    methods = {
        "dqn": {"algo": "dqn", "hyperparams": TINY},
        "jsrl": {"algo": "dqn", "hyperparams": TINY, "jsrl": {**GUIDE, "guide": f"dqn:{guide_file}"}},
        "jsrl_random": {"algo": "dqn", "hyperparams": TINY, "jsrl": {**GUIDE, "strategy": "random"}},
    }
    spec = spec_from_dict(tiny_raw(seeds=[0], methods=methods))
    storage = tmp_path / "runs"
    record_spec(spec, open_storage(storage))
    for method in methods:
        assert execute_trial(spec.trial_config("lock4", method, 0), str(storage), "", owner="me")["status"] == "finished"
    result = read_result(storage, trial_key("lock4", "jsrl", 0))
    digest = hashlib.sha256(guide_file.read_bytes()).hexdigest()
    assert result["guide"] == {"spec": f"dqn:{guide_file}", "file": str(guide_file), "sha256": digest}
    scripted = read_result(storage, trial_key("lock4", "jsrl_random", 0))["guide"]
    assert scripted == {"spec": "combination_lock?epsilon=0.1&seed=0", "file": None, "sha256": None}
    state_file = Path(trial_dir(storage, "lock4", "jsrl", 0)) / "jsrl_state.json"
    state = json.loads(state_file.read_text())
    assert result["jsrl_state_sha256"] == hashlib.sha256(state_file.read_bytes()).hexdigest()

    report = write_report(storage, reps=50)
    curriculum, env_steps = state["curriculum"], result["curve"][-1][0]
    share = f"{state['guide_steps']} / {env_steps} = {state['guide_steps'] / env_steps:.2f}"
    stage = f"{curriculum['stage']} ({len(curriculum['horizons']) - 1})"
    assert f"| jsrl | 0 | curriculum | {stage} | {curriculum['horizons'][curriculum['stage']]} | " in report
    assert f"| {len(curriculum['evaluations'])} | {share} | {digest[:12]} |" in report
    assert "| jsrl_random | 0 | random | - | drawn from " in report and "| scripted |" in report
    with (storage / "curricula.csv").open() as file:
        rows = list(csv.DictReader(file))
    assert list(rows[0]) == CURRICULA_COLUMNS
    assert {row["method"] for row in rows} == {"jsrl"}  # JSRL-Random has no curriculum to follow
    evaluations = curriculum["evaluations"]
    assert [(int(r["timestep"]), int(r["stage"]), float(r["mean_return"])) for r in rows] == [
        (e["timestep"], e["stage"], e["mean_return"]) for e in evaluations
    ]
    assert [int(r["horizon"]) for r in rows] == [curriculum["horizons"][e["stage"]] for e in evaluations]

    # A jsrl_state.json from another run: the trial's scores stay, its curriculum is refused, by name.
    state_file.write_text(json.dumps({**state, "guide_steps": state["guide_steps"] + 1}))
    report = write_report(storage, reps=50)
    assert f"- `{state_file}`: its sha256 is not the one its result.json recorded" in report
    assert "| jsrl | 0 | - | - | - | - | - (jsrl_state.json refused) |" in report and "| jsrl | 1 |" in report
    assert len((storage / "curricula.csv").read_text().splitlines()) == 1


def test_curricula_csv_fills_the_stage_rules_keys_where_the_state_holds_them(tmp_path: Path):
    spec = spec_from_dict(tiny_raw(seeds=[0, 1]))
    record_spec(spec, open_storage(tmp_path))
    states = {
        0: {  # what the callback records with the stage rule's keys and the guide's measurement
            "strategy": "curriculum",
            "roll_in": "visible",
            "guide_steps": 120,
            "guide_measurement": {"mean_return": 0.9, "ci95": [0.8, 1.0], "mean_length": 4.0, "n_episodes": 100},
            "curriculum": {
                "horizons": [3, 2, 1, 0],
                "stage": 1,
                "evaluations": [
                    {"timestep": 100, "stage": 0, "mean_return": 0.5, "horizon": 3, "target": 0.855, "guide_steps": 70},
                    {"timestep": 200, "stage": 0, "mean_return": 1.0, "horizon": 3, "target": 0.855, "guide_steps": 50},
                ],
            },
        },
        1: {  # today's keys only: the horizon from the stage, the rest blank
            "strategy": "curriculum",
            "guide_steps": 30,
            "curriculum": {
                "horizons": [3, 2, 1, 0],
                "stage": 2,
                "evaluations": [{"timestep": 100, "stage": 2, "mean_return": 0.0}],
            },
        },
    }
    for seed, state in states.items():
        guide = {"spec": "bc:guide.pt", "file": "/guides/guide.pt", "sha256": "ab"[seed] * 64}  # the file made again
        curve = [[100, 0.0, 0.0], [240, 1.0, 1.0]]
        write_result(tmp_path, spec, "lock4", "jsrl", seed, curve, jsrl_state="jsrl_state.json", guide=guide)
        (Path(trial_dir(tmp_path, "lock4", "jsrl", seed)) / "jsrl_state.json").write_text(json.dumps(state))
    report = write_report(tmp_path, reps=50)
    assert (tmp_path / "curricula.csv").read_text().splitlines() == [
        ",".join(CURRICULA_COLUMNS),
        "lock4,jsrl,0,100,0,3,0.5,0.855,0.9,0.8,1.0,70",
        "lock4,jsrl,0,200,0,3,1.0,0.855,0.9,0.8,1.0,50",
        "lock4,jsrl,1,100,2,1,0.0,,,,,",
    ]
    assert "| jsrl | 0 | curriculum | 1 (3) | 2 | 2 | 120 / 240 = 0.50 | aaaaaaaaaaaa |" in report
    assert "**jsrl's seeds ran behind 2 different guide files** (aaaaaaaaaaaa: seeds 0; bbbbbbbbbbbb: seeds 1)." in report


def test_curves_of_methods_that_overlap_are_drawn_apart(tmp_path: Path):
    import pandas as pd

    rows = [
        {"task": "t", "method": method, "seed": seed, "timestep": step, "mean_return": 0.5, "success_rate": 0.5}
        for method in ("a", "b", "c")
        for seed in range(3)
        for step in (100, 200, 300)
    ]
    figure = curves_figure(pd.DataFrame(rows), "t", ["a", "b", "c"], seed=0)
    lines = figure.axes[0].lines
    assert len(lines) == 3
    assert len({(line.get_linestyle(), line.get_marker()) for line in lines}) == 3


@pytest.mark.slow  # 12-18 s at a load average of 12 on 2 cores
def test_a_profile_that_would_be_empty_says_why(tmp_path: Path):
    spec = spec_from_dict(tiny_raw(tasks={"lock4": LOCK4, "lock6": {**LOCK4, "env_kwargs": {"horizon": 6}}}))
    storage = open_storage(tmp_path)
    record_spec(spec, storage)
    (tmp_path / "profiles.png").write_bytes(b"an earlier report's")
    report = write_report(tmp_path, reps=50)
    assert "No profile: no trial of the grid's seeds has finished yet." in report
    for method in ("dqn", "jsrl"):
        for seed in range(3):
            write_result(tmp_path, spec, "lock4", method, seed, [[100, 0.0, 0.0], [200, 0.0, 0.0]])
    report = write_report(tmp_path, reps=50)
    assert "No profile: no method has finished a grid seed on every task (no trial of lock6 yet)" in report
    for method in ("dqn", "jsrl"):
        for seed in range(3):
            write_result(tmp_path, spec, "lock6", method, seed, [[100, 0.0, 0.0], [200, 0.0, 0.0]])
    report = write_report(tmp_path, reps=50)
    assert "No profile: every run's normalised final score is 0" in report and "profiles.png" not in report
    assert not (tmp_path / "profiles.png").exists()  # not the earlier report's, as if it were this one's
    write_result(tmp_path, spec, "lock6", "jsrl", 0, [[100, 0.0, 0.0], [200, 1.0, 1.0]])
    assert "![performance profiles](profiles.png)" in write_report(tmp_path, reps=50)
    assert (tmp_path / "profiles.png").stat().st_size > 1000
