"""The sweep's storage on a real S3 API (moto's server on 127.0.0.1): trial files, skips, claims and the report."""

import io
import json
import shlex
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("yaml", reason='needs the "sweep" extra: pip install -e ".[sweep]"')

import yaml
from s3_support import CREDENTIALS, s3_server
from stable_baselines3 import DQN

from sb3_jsrl.cli import main
from sb3_jsrl.sweep import Storage, execute_trial, open_storage, read_result, spec_from_dict, trial_key
from sb3_jsrl.sweep import storage as storage_module
from sb3_jsrl.sweep.report import write_report
from sb3_jsrl.sweep.runner import record_spec
from sb3_jsrl.sweep.storage import CLAIM, acquire_claim, refresh_claim, release_claim

pytest.importorskip("moto.server")

TINY = {"learning_starts": 50, "policy_kwargs": {"net_arch": [8]}}
GUIDE = {"guide": "combination_lock?epsilon=0.1&seed={seed}", "eval_freq": 100, "n_eval_episodes": 2, "n_guide_episodes": 2}
RAW = {
    "name": "tiny",
    "budget": 250,
    "eval": {"freq": 100, "episodes": 2},
    "seeds": [0, 1],
    "tasks": {
        "lock4": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}},
        "bad": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"no_such_kwarg": 1}},
    },
    "methods": {"dqn": {"algo": "dqn", "hyperparams": TINY}, "jsrl": {"algo": "dqn", "hyperparams": TINY, "jsrl": GUIDE}},
}


@pytest.fixture(scope="module")
def query() -> Iterator[str]:
    with pytest.MonkeyPatch.context() as patch:
        for name, value in CREDENTIALS.items():
            patch.setenv(name, value)
        with s3_server("sweeps") as uri_query:
            yield uri_query


@pytest.mark.slow
def test_a_trial_writes_its_files_to_the_bucket_like_to_a_folder(query: str, tmp_path: Path, capsys):
    uri = f"s3://sweeps/trial{query}"
    storage = open_storage(uri)
    assert not storage.local and storage.locate("x") == "s3://sweeps/trial/x"
    config = spec_from_dict(RAW).trial_config("lock4", "jsrl", 0)
    assert execute_trial(config, uri, "the command", owner="me")["status"] == "finished"
    key = trial_key("lock4", "jsrl", 0)
    assert storage.exists(f"{key}/result.json") and not storage.exists(f"{key}/{CLAIM}")
    assert json.loads(storage.read_text(f"{key}/jsrl_state.json") or "null")["strategy"] == "curriculum"
    model = DQN.load(io.BytesIO(storage.read_bytes(f"{key}/model.zip") or b""))
    assert model.num_timesteps >= 250
    from_bucket = read_result(uri, key)
    execute_trial(config, str(tmp_path), "the command", owner="me")
    assert from_bucket is not None and from_bucket["curve"] == read_result(tmp_path, key)["curve"]
    assert execute_trial(config, uri, "the command", owner="me") == {"status": "skipped"}
    # A failing trial leaves its traceback in the bucket and no result.
    bad = spec_from_dict(RAW).trial_config("bad", "dqn", 0)
    assert execute_trial(bad, uri, "", owner="me", attempt=1)["status"] == "failed"
    execute_trial(bad, uri, "", owner="me", attempt=2)
    error = storage.read_text(f"{trial_key('bad', 'dqn', 0)}/error.txt") or ""
    assert "no_such_kwarg" in error and "--- attempt 1" in error and "--- attempt 2" in error
    assert read_result(uri, trial_key("bad", "dqn", 0)) is None
    # `sweep trial` into the bucket; its command line, quoted, is the one recorded.
    spec_file = tmp_path / "tiny.yml"
    spec_file.write_text(yaml.safe_dump(RAW))
    argv = ["sweep", "trial", str(spec_file), "--task", "lock4", "--method", "dqn", "--seed", "1", "--storage", uri]
    assert main(argv) == 0
    assert "wrote s3://sweeps/trial/trials/lock4/dqn/seed_1/result.json" in capsys.readouterr().out
    recorded = read_result(uri, trial_key("lock4", "dqn", 1))
    assert recorded is not None and shlex.split(recorded["command"]) == ["sb3-jsrl", *argv]


@pytest.mark.slow
def test_object_store_claims_admit_at_most_one_writer(query: str, monkeypatch: pytest.MonkeyPatch):
    uri = f"s3://sweeps/claims{query}"
    key = trial_key("lock4", "dqn", 0)
    first, second = Storage(uri), Storage(uri)  # two processes' clients
    assert acquire_claim(first, key, "first")
    assert not acquire_claim(second, key, "second")
    release_claim(second, key, "second")  # not its claim: nothing happens
    assert not acquire_claim(second, key, "second")
    held = json.loads(first.read_text(f"{key}/{CLAIM}") or "{}")
    refresh_claim(second, key, "second")  # not its claim: left as it is
    assert json.loads(first.read_text(f"{key}/{CLAIM}") or "{}") == held
    refresh_claim(first, key, "first")  # the holder's heartbeat writes the claim again
    refreshed = json.loads(first.read_text(f"{key}/{CLAIM}") or "{}")
    assert refreshed["token"] == held["token"] and refreshed["time"] > held["time"]
    release_claim(first, key, "first")
    assert not first.exists(f"{key}/{CLAIM}")
    # Claimants racing for one trial: never two hold it. One whose read-to-written time exceeds the settle time gives
    # up, so on a loaded machine a round may end with none (the trial is left to a later run).
    rounds = []
    for round_ in range(3):
        racing = f"{key}_{round_}"
        barrier, won = threading.Barrier(3), []

        def claim(name: str, race: str = racing, start: threading.Barrier = barrier, winners: list = won) -> None:
            start.wait()
            if acquire_claim(Storage(uri), race, name):
                winners.append(name)

        threads = [threading.Thread(target=claim, args=(f"c{i}",)) for i in range(3)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        assert len(won) <= 1, won
        rounds.append(len(won))
    assert sum(rounds) >= 1, rounds
    # A claim whose heartbeat stopped is taken over.
    assert acquire_claim(first, key, "first")
    monkeypatch.setattr(storage_module, "STALE_CLAIM_SECONDS", 0.0)
    assert acquire_claim(second, key, "second")
    assert json.loads(first.read_text(f"{key}/{CLAIM}") or "{}")["owner"] == "second"


@pytest.mark.slow
def test_report_from_the_bucket(query: str):
    uri = f"s3://sweeps/report{query}"
    storage = open_storage(uri)
    spec = spec_from_dict({**RAW, "tasks": {"lock4": RAW["tasks"]["lock4"]}})
    record_spec(spec, storage)
    for method, final in (("dqn", 0.0), ("jsrl", 1.0)):
        for seed in (0, 1):
            result = {
                "complete": True,
                "task": "lock4",
                "method": method,
                "seed": seed,
                "curve": [[100, 0.0, 0.0], [200, final, final]],
                "config": spec.trial_config("lock4", method, seed),
            }
            storage.write(f"{trial_key('lock4', method, seed)}/result.json", json.dumps(result))
    report = write_report(uri, reps=100)
    assert "4/4 trials complete" in report and "| jsrl over dqn | 2 | 1 [" in report
    assert f"sb3-jsrl sweep report {shlex.quote(uri)}" in report
    assert storage.read_text("report.md") == report
    assert (storage.read_text("scores.csv") or "").splitlines()[0] == "task,method,seed,timestep,mean_return,success_rate"
    assert storage.exists("curves_lock4.png") and storage.exists("profiles.png") and storage.exists("curricula.csv")
