import io
import json
import os
import tempfile
import time
import warnings
from pathlib import Path

import pytest

pytest.importorskip("yaml", reason='needs the "sweep" extra: pip install -e ".[sweep]"')

import numpy as np
import torch as th
import yaml

from sb3_jsrl.cli import main
from sb3_jsrl.sweep import SweepSpec, execute_trial, open_storage, read_result, spec_from_dict, trial_dir, trial_key
from sb3_jsrl.sweep.progress import Progress
from sb3_jsrl.sweep.report import prediction_interval, write_report
from sb3_jsrl.sweep.storage import CLAIM, STALE_CLAIM_SECONDS, Storage, acquire_claim, release_claim
from sb3_jsrl.sweep.trial import evaluate_learner

TINY = {"learning_starts": 50, "policy_kwargs": {"net_arch": [8]}}
GUIDE = {"guide": "combination_lock?epsilon=0.1&seed={seed}", "eval_freq": 100, "n_eval_episodes": 2, "n_guide_episodes": 2}


def tiny_raw(**changes):
    raw = {
        "name": "tiny",
        "budget": 250,
        "eval": {"freq": 100, "episodes": 2},
        "seeds": [0, 1],
        "tasks": {"lock4": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}}},
        "methods": {"dqn": {"algo": "dqn", "hyperparams": TINY}, "jsrl": {"algo": "dqn", "hyperparams": TINY, "jsrl": GUIDE}},
    }
    raw.update(changes)
    return raw


def tiny_spec(**changes):
    return spec_from_dict(tiny_raw(**changes))


def test_a_trial_writes_its_result_model_and_curriculum(tmp_path: Path):
    spec = tiny_spec()
    outcome = execute_trial(spec.trial_config("lock4", "jsrl", 0), str(tmp_path), "the command", owner="me")
    assert outcome["status"] == "finished"
    directory = Path(trial_dir(tmp_path, "lock4", "jsrl", 0))
    assert directory == tmp_path / "trials" / "lock4" / "jsrl" / "seed_0"
    result = json.loads((directory / "result.json").read_text())
    # Evaluations at 100 and 200 steps, and one at the end of the budget (a guide stretch may run a few steps past it).
    assert [point[0] for point in result["curve"]][:2] == [100, 200] and 250 <= result["curve"][-1][0] <= 254
    assert all(point[2] in (0.0, 0.5, 1.0) for point in result["curve"])  # the lock reports is_success
    assert result["config"]["jsrl"]["guide"] == "combination_lock?epsilon=0.1&seed=0"
    assert set(result["versions"]) == {"sb3-jsrl", "stable-baselines3", "sb3-contrib", "gymnasium", "torch", "ray"}
    assert result["command"] == "the command" and result["wall_time_s"] > 0
    assert (directory / "model.zip").is_file() and not (directory / CLAIM).exists()
    state = json.loads((directory / "jsrl_state.json").read_text())
    assert state["strategy"] == "curriculum"
    # Finished trials are skipped, not run again.
    again = execute_trial(spec.trial_config("lock4", "jsrl", 0), str(tmp_path), "the command", owner="me")
    assert again == {"status": "skipped"}


def test_a_trial_leaves_no_logger_folder_in_the_system_temporary_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    system_tmp = tmp_path / "system_tmp"
    system_tmp.mkdir()
    monkeypatch.delenv("SB3_LOGDIR")
    monkeypatch.setattr(tempfile, "tempdir", str(system_tmp))
    spec = tiny_spec()
    for method in ("dqn", "jsrl"):
        assert (
            execute_trial(spec.trial_config("lock4", method, 0), str(tmp_path / "runs"), "", owner="me")["status"]
            == "finished"
        )
    assert not list(system_tmp.glob("SB3-*"))  # torch may put its own cache there (torchinductor_<user>)
    # The curriculum is saved for the JSRL method only, as result.json says.
    for method, state in (("dqn", None), ("jsrl", "jsrl_state.json")):
        directory = Path(trial_dir(tmp_path / "runs", "lock4", method, 0))
        assert json.loads((directory / "result.json").read_text())["jsrl_state"] == state
        assert (directory / "jsrl_state.json").exists() == (state is not None)


@pytest.mark.parametrize(
    "algo, hyperparams",
    [("ppo", {"n_steps": 32, "batch_size": 32, "n_epochs": 1}), ("a2c", {"n_steps": 8})],  # A2C writes into policy_kwargs
)
def test_an_on_policy_trial_counts_the_hidden_roll_in_in_its_budget_and_curve(tmp_path: Path, algo, hyperparams):
    hyperparams = {**hyperparams, "policy_kwargs": {"net_arch": [8]}}
    jsrl = {**GUIDE, "horizons": [3], "roll_in": "hidden"}
    spec = tiny_spec(budget=400, methods={"jsrl": {"algo": algo, "hyperparams": hyperparams, "jsrl": jsrl}})
    outcome = execute_trial(spec.trial_config("lock4", "jsrl", 0), str(tmp_path), "the command", owner="me")
    assert outcome["status"] == "finished", outcome
    directory = Path(trial_dir(tmp_path, "lock4", "jsrl", 0))
    curve = json.loads((directory / "result.json").read_text())["curve"]
    guide_steps = json.loads((directory / "jsrl_state.json").read_text())["guide_steps"]
    # The guide takes 3 of every 4 steps of the 4-lock: the learner saw about a quarter of the 400 env steps.
    assert guide_steps > 200
    steps = [point[0] for point in curve]
    assert steps[:3] == sorted(steps[:3]) and 100 <= steps[0] < 104
    assert 400 <= steps[-1] < 404


def test_a_trial_stops_once_the_learner_reaches_the_success_rate(tmp_path: Path):
    # A one-step lock: DQN learns its immediate reward within a few hundred steps, far inside the budget.
    spec = tiny_spec(
        budget=3000,
        eval={"freq": 100, "episodes": 2, "stop_at_success": 1.0},
        tasks={"lock1": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 1}}},
        methods={"dqn": {"algo": "dqn", "hyperparams": {**TINY, "train_freq": 1, "exploration_fraction": 0.01}}},
    )
    assert (
        execute_trial(spec.trial_config("lock1", "dqn", 0), str(tmp_path), "the command", owner="me")["status"] == "finished"
    )
    curve = json.loads((Path(trial_dir(tmp_path, "lock1", "dqn", 0)) / "result.json").read_text())["curve"]
    assert curve[-1][2] == 1.0 and curve[-1][0] < 3000
    assert all(point[2] < 1.0 for point in curve[:-1])


def test_an_iql_trial_trains_offline_first_when_the_method_asks(tmp_path: Path):
    from bc_support import expert_dataset, register_toy_env

    from sb3_jsrl.iql import IQL

    expert_dataset("test/box-v0", n_episodes=5)
    iql = {"algo": "iql", "hyperparams": {"learning_starts": 50, "batch_size": 16, "policy_kwargs": {"net_arch": [8]}}}
    spec = tiny_spec(
        budget=100,
        tasks={"toy": {"env": register_toy_env(), "env_kwargs": {}}},
        methods={"online": iql, "pretrained": {**iql, "offline_pretrain": {"dataset": "test/box-v0", "gradient_steps": 30}}},
    )
    updates = {}
    for method in ("online", "pretrained"):
        assert execute_trial(spec.trial_config("toy", method, 0), str(tmp_path), "cmd", owner="me")["status"] == "finished"
        updates[method] = IQL.load(Path(trial_dir(tmp_path, "toy", method, 0)) / "model.zip")._n_updates
    assert updates["pretrained"] == updates["online"] + 30


def test_the_zero_q_head_policy_starts_every_q_value_at_zero():
    from stable_baselines3 import DQN

    from sb3_jsrl.sweep.policies import SWEEP_POLICIES

    model = DQN(SWEEP_POLICIES["ZeroQHeadMlpPolicy"][1], "sb3_jsrl/CombinationLock-v0", policy_kwargs={"net_arch": [8]})
    observations = th.as_tensor(np.eye(model.observation_space.shape[0], dtype=np.float32))
    for network in (model.q_net, model.q_net_target):
        assert th.count_nonzero(network(observations)) == 0


def test_the_theorem_policy_breaks_greedy_ties_uniformly_from_the_model_seed():
    from stable_baselines3 import DQN

    from sb3_jsrl.sweep.policies import SWEEP_POLICIES

    def greedy_actions(policy: str, seed: int) -> np.ndarray:
        model = DQN(SWEEP_POLICIES[policy][1], "sb3_jsrl/CombinationLock-v0", policy_kwargs={"net_arch": [8]}, seed=seed)
        observations = np.tile(np.eye(13, dtype=np.float32), (100, 1))  # every Q-value 0: all four actions tie
        return model.predict(observations, deterministic=True)[0]

    first = greedy_actions("ZeroQHeadMlpPolicy", 0)
    assert (first == 0).all()  # the committed lock_theory results' learner: ties to action 0
    uniform = greedy_actions("ZeroQUniformTieMlpPolicy", 0)
    counts = np.bincount(uniform, minlength=4)
    # 1300 uniform draws over 4 actions: 325 each, sd 15.6; 250-400 is beyond 4.8 sd either way.
    assert ((250 < counts) & (counts < 400)).all(), counts
    assert np.array_equal(uniform, greedy_actions("ZeroQUniformTieMlpPolicy", 0))  # the model's seed fixes the draws
    assert not np.array_equal(uniform, greedy_actions("ZeroQUniformTieMlpPolicy", 1))


def test_the_theorem_policy_takes_the_greedy_action_when_it_is_unique():
    from stable_baselines3 import DQN

    from sb3_jsrl.sweep.policies import SWEEP_POLICIES

    model = DQN(SWEEP_POLICIES["ZeroQUniformTieMlpPolicy"][1], "sb3_jsrl/CombinationLock-v0", policy_kwargs={"net_arch": [8]})
    with th.no_grad():
        model.q_net.q_net[-1].bias[:] = th.tensor([0.0, 0.0, 0.5, 0.0])
    observations = np.tile(np.eye(13, dtype=np.float32), (10, 1))
    assert (model.predict(observations, deterministic=True)[0] == 2).all()


def test_the_trial_command_reproduces_the_curve(tmp_path: Path):
    raw = {
        "name": "tiny",
        "budget": 250,
        "eval": {"freq": 50, "episodes": 2},
        "seeds": [0, 1],
        "tasks": {"lock4": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}}},
        "methods": {"jsrl": {"algo": "dqn", "hyperparams": TINY, "jsrl": GUIDE}},
    }
    spec_file = tmp_path / "spec.yml"
    spec_file.write_text(yaml.safe_dump(raw))
    execute_trial(spec_from_dict(raw).trial_config("lock4", "jsrl", 1), str(tmp_path / "a"), "", owner="me")
    argv = ["sweep", "trial", str(spec_file), "--task", "lock4", "--method", "jsrl", "--seed", "1"]
    argv += ["--storage", str(tmp_path / "b")]
    assert main(argv) == 0
    first, second = (read_result(tmp_path / name, trial_key("lock4", "jsrl", 1)) for name in "ab")
    assert first is not None and second is not None
    assert first["curve"] == second["curve"]
    assert second["command"] == "sb3-jsrl sweep trial " + " ".join(argv[2:])
    states = [(tmp_path / name / "trials" / "lock4" / "jsrl" / "seed_1" / "jsrl_state.json").read_text() for name in "ab"]
    assert states[0] == states[1]


def test_a_seed_outside_the_grid_runs_alone_and_reports_show_it_apart(tmp_path: Path):
    raw = tiny_raw(seeds=[0])
    spec_file = tmp_path / "spec.yml"
    spec_file.write_text(yaml.safe_dump(raw))
    storage = tmp_path / "runs"
    assert (
        main(
            ["sweep", "trial", str(spec_file), "--task", "lock4", "--method", "dqn", "--seed", "99", "--storage", str(storage)]
        )
        == 0
    )
    result = read_result(storage, trial_key("lock4", "dqn", 99))
    assert result is not None and result["config"]["seed"] == 99
    report = write_report(storage, reps=50)
    assert "0/2 trials complete" in report and "seed_99" not in report
    assert "| dqn | 0 | - | - | - | - |" in report  # the grid's cell has no trial, so nothing to check seed 99 against
    assert f"| dqn | 99 | {result['curve'][-1][1]:.3g} | -, - |" in report
    with pytest.raises(ValueError, match="non-negative integer, got -1"):
        spec_from_dict(raw).trial_config("lock4", "dqn", -1)


def test_a_failing_trial_records_its_traceback_and_writes_no_result(tmp_path: Path):
    spec = tiny_spec(tasks={"bad": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"no_such_kwarg": 1}}})
    outcome = execute_trial(spec.trial_config("bad", "dqn", 0), str(tmp_path), "", owner="me", attempt=1)
    execute_trial(spec.trial_config("bad", "dqn", 0), str(tmp_path), "", owner="me", attempt=2)
    assert outcome["status"] == "failed" and "no_such_kwarg" in outcome["error"]
    directory = Path(trial_dir(tmp_path, "bad", "dqn", 0))
    text = (directory / "error.txt").read_text()
    assert "Traceback" in text and "--- attempt 1" in text and "--- attempt 2" in text
    assert read_result(tmp_path, trial_key("bad", "dqn", 0)) is None and not (directory / CLAIM).exists()


def test_claims_exclude_a_second_writer_until_released_or_stale(tmp_path: Path):
    storage, key = open_storage(tmp_path), trial_key("lock4", "jsrl", 0)
    path = Path(trial_dir(tmp_path, "lock4", "jsrl", 0)) / CLAIM
    assert acquire_claim(storage, key, "first")
    assert not acquire_claim(storage, key, "second")
    spec = tiny_spec()
    # A trial whose folder is claimed by a live sweep is left to it.
    config = spec.trial_config("lock4", "dqn", 0)
    assert acquire_claim(storage, trial_key("lock4", "dqn", 0), "other sweep")
    assert execute_trial(config, str(tmp_path), "", owner="me") == {"status": "held"}
    release_claim(storage, key, "second")  # not its claim: nothing happens
    assert not acquire_claim(storage, key, "second")
    release_claim(storage, key, "first")
    assert acquire_claim(storage, key, "second")
    # A claim whose heartbeat stopped is taken over.
    old = time.time() - STALE_CLAIM_SECONDS - 1
    os.utime(path, (old, old))
    assert acquire_claim(storage, key, "third")
    assert json.loads(path.read_text())["owner"] == "third"
    assert [child.name for child in path.parent.iterdir()] == [CLAIM]  # the stale claim is gone, not set aside
    # A claim being written (created, still empty) is held.
    path.unlink()
    path.write_text("")
    assert not acquire_claim(storage, key, "fourth")


def test_a_claim_of_a_dead_process_on_this_host_is_taken_over(tmp_path: Path):
    storage, key = open_storage(tmp_path), trial_key("lock4", "jsrl", 0)
    path = Path(trial_dir(tmp_path, "lock4", "jsrl", 0)) / CLAIM
    assert acquire_claim(storage, key, "dead")
    claim = json.loads(path.read_text())
    claim["pid"] = 2**22 + 12345  # above Linux's default pid_max: no such process
    path.write_text(json.dumps(claim))
    assert acquire_claim(storage, key, "alive")


def test_storage_that_pyarrow_cannot_open_is_refused(tmp_path: Path):
    with pytest.raises(ValueError, match=r"pyarrow\.fs cannot open this URI"):
        Storage("nosuchscheme://bucket/lock")
    with pytest.raises(TypeError, match="str or Path"):
        open_storage(3)  # type: ignore[arg-type]
    # A file:// URI is a local folder: temp file + rename, exclusive claims.
    storage = open_storage(f"file://{tmp_path}/runs")
    assert storage.local and storage.portable == f"file://{tmp_path}/runs"
    storage.write("trials/t/m/seed_0/result.json", json.dumps({"complete": True}))
    assert read_result(tmp_path / "runs", "trials/t/m/seed_0") == {"complete": True}
    assert acquire_claim(storage, "trials/t/m/seed_0", "me")
    assert not acquire_claim(open_storage(tmp_path / "runs"), "trials/t/m/seed_0", "you")


def test_success_rate_is_none_when_the_env_reports_none():
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = DummyVecEnv([lambda: Monitor(gym.make("CartPole-v1"))])
    model = DQN("MlpPolicy", env, policy_kwargs={"net_arch": [8]})
    mean_return, success = evaluate_learner(model, env, 2)
    assert mean_return > 0 and success is None


def test_progress_line_counts_and_estimate():
    stream = io.StringIO()
    progress = Progress("lock", total=4, stream=stream)
    progress.start -= 60
    progress.update(finished=1, running=2, pending=1, failed=1)
    line = stream.getvalue()
    assert "1/4 finished, 2 running, 1 pending, 1 failed" in line and "0:01:00 elapsed" in line
    assert "~0:01:00 left" in line  # two of four done in a minute
    progress.trials_start = progress.start + 30  # the first 30 s were set-up: the estimate counts the trials' time
    assert "~0:00:30 left" in progress.line(finished=1, running=2, pending=1, failed=1)
    quiet = io.StringIO()
    Progress("lock", total=4, quiet=True, stream=quiet).update(1, 2, 1, 0)
    assert quiet.getvalue() == ""


def _fake_result(storage: Path, task: str, method: str, seed: int, curve: list) -> None:
    """A trial's result.json with the config the storage's recorded spec gives it, and the curve given."""
    directory = Path(trial_dir(storage, task, method, seed))
    directory.mkdir(parents=True)
    record = json.loads((storage / "sweep.json").read_text())["spec"] if (storage / "sweep.json").exists() else None
    config = SweepSpec.from_record(record, "sweep.json").trial_config(task, method, seed) if record else None
    result = {"complete": True, "task": task, "method": method, "seed": seed, "curve": curve, "config": config}
    (directory / "result.json").write_text(json.dumps(result))


def test_report_on_a_partial_sweep(tmp_path: Path):
    from sb3_jsrl.sweep.runner import record_spec

    spec = tiny_spec(seeds=[0, 1, 2, 3, 4])
    record_spec(spec, open_storage(tmp_path))
    for seed in range(5):
        _fake_result(tmp_path, "lock4", "jsrl", seed, [[100, 0.5, 0.5], [200, 1.0, 1.0]])
    for seed in range(3):
        _fake_result(tmp_path, "lock4", "dqn", seed, [[100, 0.0, 0.0], [200, float(seed == 0), float(seed == 0)]])
    Path(trial_dir(tmp_path, "lock4", "dqn", 3)).mkdir(parents=True)
    (Path(trial_dir(tmp_path, "lock4", "dqn", 3)) / "error.txt").write_text("Traceback ...")
    report = write_report(tmp_path, reps=200)
    assert (tmp_path / "report.md").read_text() == report
    assert "8/10 trials complete" in report
    assert "Missing (2): lock4/dqn/seed_3, lock4/dqn/seed_4" in report
    assert "Failed (see their error.txt): lock4/dqn/seed_3" in report
    assert "| jsrl | 5 | 1 [1, 1] | 0.75 [0.75, 0.75] | 1.00 |" in report
    assert "| dqn | 3 | " in report
    # jsrl beats dqn on the 3 paired seeds except where dqn also opened the lock: P = (1 + 1 + 0.5) / 3.
    assert "| jsrl over dqn | 3 | 0.833 [" in report
    assert (tmp_path / "curves_lock4.png").stat().st_size > 1000 and (tmp_path / "profiles.png").is_file()
    scores = (tmp_path / "scores.csv").read_text().splitlines()
    assert scores[0] == "task,method,seed,timestep,mean_return,success_rate" and len(scores) == 1 + 16


def _fake_five_seeds(storage: Path) -> None:
    """Five seeds of lock4 with different scores, jsrl above dqn: what a bootstrap can resample differently."""
    for seed, (low, high) in enumerate([(0.3, 0.5), (0.2, 0.6), (0.4, 0.9), (0.1, 0.3), (0.5, 0.7)]):
        _fake_result(storage, "lock4", "jsrl", seed, [[100, low, low], [200, high, high]])
        _fake_result(storage, "lock4", "dqn", seed, [[100, low / 2, low / 2], [200, low, low]])


def test_a_report_made_again_has_the_same_intervals_and_leaves_numpys_global_rng_alone(tmp_path: Path):
    """rliable resamples with numpy's global RNG: the report seeds it for its bootstraps and gives the caller's back."""
    from sb3_jsrl.sweep.runner import record_spec

    record_spec(tiny_spec(seeds=[0, 1, 2, 3, 4]), open_storage(tmp_path))
    _fake_five_seeds(tmp_path)
    reports = []
    for global_seed in (0, 4):  # two global states under which rliable's own intervals differ
        np.random.seed(global_seed)
        reports.append(write_report(tmp_path, reps=300))
        assert np.random.randint(1 << 30) == np.random.RandomState(global_seed).randint(1 << 30)
    assert reports[0] == reports[1]


def test_a_cells_intervals_do_not_depend_on_the_order_of_its_trials_rows(tmp_path: Path):
    """A bootstrap's resamples depend on the order of its data: the report takes a cell's seeds in seed order."""
    from sb3_jsrl.sweep.report import _task_section, load_scores, trial_scores

    _fake_five_seeds(tmp_path)
    scores = load_scores(tmp_path)
    shuffled = scores.sample(frac=1.0, random_state=3)
    bases = {"dqn": None, "jsrl": "dqn"}
    sections = [
        _task_section(trial_scores(table), "lock4", ["dqn", "jsrl"], bases, 300, range(5)) for table in (scores, shuffled)
    ]
    assert sections[0] == sections[1]


def test_a_task_without_results_yet_is_reported_and_plotted_without_a_warning(tmp_path: Path):
    from sb3_jsrl.sweep.runner import record_spec

    lock = {"env": "sb3_jsrl/CombinationLock-v0"}
    spec = tiny_spec(tasks={"lock4": {**lock, "env_kwargs": {"horizon": 4}}, "lock6": {**lock, "env_kwargs": {"horizon": 6}}})
    record_spec(spec, open_storage(tmp_path))
    for method in ("dqn", "jsrl"):
        _fake_result(tmp_path, "lock4", method, 0, [[100, 0.0, 0.0], [200, 1.0, 1.0]])
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="No artists with labels")  # matplotlib's, for a legend of nothing
        report = write_report(tmp_path, reps=50)
    assert "2/8 trials complete" in report and "## lock6" in report and "| jsrl | 0 | - | - | - |" in report
    assert (tmp_path / "curves_lock6.png").stat().st_size > 0


def test_a_report_adds_the_trials_of_an_earlier_scores_file_that_the_storage_does_not_hold(tmp_path: Path):
    """A storage lost after its report: the report of the trials run since, with the earlier ones, is the whole one."""
    from sb3_jsrl.sweep.runner import record_spec

    whole, lost, since = tmp_path / "whole", tmp_path / "lost", tmp_path / "since"
    for storage in (whole, lost, since):
        record_spec(tiny_spec(seeds=[0, 1, 2, 3, 4]), open_storage(storage))
    rerun = [[100, 0.0, 0.0], [200, 0.9, 0.9]]  # dqn seed 0, run again since: the storage's run wins over the file's
    for seed, (low, high) in enumerate([(0.3, 0.5), (0.2, 0.6), (0.4, 0.9), (0.1, 0.3), (0.5, 0.7)]):
        dqn = [[100, low / 2, low / 2], [200, low, low]]
        for storage in (whole, lost if seed < 3 else since):
            _fake_result(storage, "lock4", "jsrl", seed, [[100, low, low], [200, high, high]])
            _fake_result(storage, "lock4", "dqn", seed, rerun if storage == whole and seed == 0 else dqn)
    _fake_result(since, "lock4", "dqn", 0, rerun)
    write_report(lost, reps=200)
    expected = write_report(whole, reps=200)
    assert main(["sweep", "report", str(since), "--reps", "200", "--earlier", str(lost / "scores.csv")]) == 0
    report = (since / "report.md").read_text()
    assert f"Trials this storage does not hold, from earlier reports' scores: 5 from {lost / 'scores.csv'}." in report
    assert f"this report: `sb3-jsrl sweep report {since} --earlier {lost / 'scores.csv'}`" in report
    assert "10/10 trials complete" in report
    assert report.split("## lock4", 1)[1] == expected.split("## lock4", 1)[1]
    assert sorted((since / "scores.csv").read_text().splitlines()) == sorted((whole / "scores.csv").read_text().splitlines())


def test_a_prediction_interval_holds_a_further_seed_95_times_in_100():
    rng = np.random.default_rng(0)
    draws = rng.normal(0.3, 0.1, size=(4000, 6))  # five seeds and a further one
    inside = [low <= further <= high for *seeds, further in draws for low, high in [prediction_interval(np.array(seeds))]]
    assert 0.935 < np.mean(inside) < 0.965  # 0.95 +- 4.4 standard errors; without the further seed's own spread, ~0.92
    with pytest.raises(ValueError, match="at least 2 seeds' scores, got shape \\(1,\\)"):
        prediction_interval(np.array([0.5]))


def test_seeds_outside_the_grid_are_checked_against_the_grids_intervals_not_pooled_with_it(tmp_path: Path):
    from sb3_jsrl.sweep.runner import record_spec

    grid_only, storage, since = tmp_path / "grid", tmp_path / "runs", tmp_path / "since"
    lock = {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}, "score_range": [0, 1]}
    for folder in (grid_only, storage, since):
        record_spec(tiny_spec(seeds=[0, 1, 2, 3, 4], tasks={"lock4": lock}), open_storage(folder))
    for seed, final in enumerate([0.5, 0.55, 0.6, 0.65, 0.7]):
        for folder in (grid_only, storage):
            _fake_result(folder, "lock4", "jsrl", seed, [[100, final, final], [200, final, final]])
    for seed, final in ((97, 0.4), (98, 0.2)):
        _fake_result(storage, "lock4", "jsrl", seed, [[100, final, final], [200, final, final]])
    expected, report = write_report(grid_only, reps=200), write_report(storage, reps=200)
    # Mean 0.6, sd 0.079 over 5 seeds: 0.6 +- t(0.975, 4) * 0.079 * sqrt(1 + 1/5) = [0.36, 0.84].
    assert "| jsrl | 5 | 0.6 [0.533, 0.667] | 0.6 [0.533, 0.667] | 0.60 | [0.36, 0.84], [0.36, 0.84] |" in report
    outside = report[report.index("Seeds outside the grid") : report.index("## Performance profiles")]
    assert report.replace(outside, "").split("## lock4")[1] == expected.split("## lock4")[1]
    assert "| jsrl | 97 | 0.4 | below, inside | 0.4 | below, inside |" in report
    assert "| jsrl | 98 | 0.2 | below, below | 0.2 | below, below |" in report
    # An earlier report's scores.csv with those seeds stands in for the storage.
    assert write_report(since, reps=200, earlier=[storage / "scores.csv"]).split("## lock4")[1] == report.split("## lock4")[1]


def test_an_earlier_scores_file_of_another_sweep_or_format_is_refused(tmp_path: Path):
    from sb3_jsrl.sweep.runner import record_spec

    record_spec(tiny_spec(), open_storage(tmp_path))
    other = tmp_path / "other.csv"
    other.write_text("task,method,seed,timestep,mean_return,success_rate\nlock6,dqn,0,100,0.0,0.0\n")
    with pytest.raises(ValueError, match=r"other.csv has tasks \['lock6'\] that sweep 'tiny' does not have: \['lock4'\]"):
        write_report(tmp_path, reps=50, earlier=[other])
    other.write_text("task,method,seed,timestep,mean_return\nlock4,dqn,0,100,0.0\n")
    with pytest.raises(ValueError, match=r"other.csv has the columns .* expected a sweep report's"):
        write_report(tmp_path, reps=50, earlier=[other])
    assert not (tmp_path / "report.md").exists()


def test_an_earlier_scores_file_keeps_task_and_method_names_that_look_like_numbers(tmp_path: Path):
    from sb3_jsrl.sweep.runner import record_spec

    lock = {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}}
    record_spec(tiny_spec(tasks={"4": lock}, methods={"1": {"algo": "dqn", "hyperparams": TINY}}), open_storage(tmp_path))
    earlier = tmp_path / "earlier.csv"
    earlier.write_text("task,method,seed,timestep,mean_return,success_rate\n4,1,0,100,0.0,0.0\n4,1,0,200,1.0,1.0\n")
    report = write_report(tmp_path, reps=50, earlier=[earlier])
    assert "1 from" in report and "| 1 | 1 | 1 [1, 1] |" in report
