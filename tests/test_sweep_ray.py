"""The sweep on a real two-node Ray cluster (ray.cluster_utils.Cluster, 1 CPU per node), started once for the module."""

import _thread
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("yaml", reason='needs the "sweep" extra: pip install -e ".[sweep]"')

import yaml
from s3_support import CREDENTIALS, s3_server

from sb3_jsrl.cli import main
from sb3_jsrl.sweep import execute_trial, load_spec, open_storage, read_result, run_sweep, trial_dir, trial_key

ray = pytest.importorskip("ray")
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray_cluster")]

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
GUIDE = "combination_lock?epsilon=0.1&seed={seed}"
TINY = {"learning_starts": 50, "policy_kwargs": {"net_arch": [8]}}
SPEC = {
    "name": "tiny",
    "budget": 200,
    "eval": {"freq": 100, "episodes": 2},
    "seeds": [0, 1],
    "tasks": {"lock4": {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"horizon": 4}}},
    "methods": {
        "dqn": {"algo": "dqn", "hyperparams": TINY},
        "jsrl": {"algo": "dqn", "hyperparams": TINY, "jsrl": {"guide": GUIDE, "eval_freq": 100}},
    },
}


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    from ray.cluster_utils import Cluster

    memory = 100 * 1024**2
    with pytest.MonkeyPatch.context() as patch:
        # The nodes' processes inherit these: dummy S3 credentials, as real nodes have theirs in env or an instance role.
        for name, value in CREDENTIALS.items():
            patch.setenv(name, value)
        cluster = Cluster(
            initialize_head=True, head_node_args={"num_cpus": 1, "object_store_memory": memory, "include_dashboard": False}
        )
        try:
            cluster.add_node(num_cpus=1, object_store_memory=memory)
            ray.init(address=cluster.address, log_to_driver=False)
            yield cluster.address
        finally:
            ray.shutdown()
            cluster.shutdown()


def test_two_nodes_share_a_four_trial_sweep_and_a_rerun_skips_it(cluster: str, tmp_path: Path, capsys):
    spec_file = tmp_path / "tiny.yml"
    spec_file.write_text(yaml.safe_dump(SPEC))
    storage = tmp_path / "runs"
    summary = run_sweep(load_spec(spec_file), storage, quiet=True)
    assert (summary.total, summary.finished, summary.failed) == (4, 4, 0)
    assert summary.setup_s > 0 and summary.trials_s > 0  # the workers' warm-up is timed apart from the trials
    results = [read_result(storage, trial_key("lock4", method, seed)) for method in ("dqn", "jsrl") for seed in (0, 1)]
    assert all(result is not None for result in results)
    assert len({result["ray_node"] for result in results}) == 2
    assert results[0]["command"] == (
        f"sb3-jsrl sweep trial {spec_file} --task lock4 --method dqn --seed 0 --storage {storage}"
    )
    # The same trial alone, in this process, gives the same curve.
    alone = tmp_path / "alone"
    execute_trial(load_spec(spec_file).trial_config("lock4", "jsrl", 1), str(alone), "", owner="test")
    assert read_result(alone, trial_key("lock4", "jsrl", 1))["curve"] == results[3]["curve"]
    capsys.readouterr()
    assert main(["sweep", "run", str(spec_file), "--storage", str(storage), "--address", cluster, "--quiet"]) == 0
    assert "0 trials finished now, 4 before" in capsys.readouterr().out


def test_the_sweep_example_runs_on_its_own_ray_beside_a_running_cluster(cluster: str, tmp_path: Path):
    """examples/sweep_lock.py --smoke gives no address: Ray embedded, not the cluster Ray's default would join."""
    out = tmp_path / "out"
    command = [sys.executable, str(EXAMPLES / "sweep_lock.py"), "--smoke", "--out", str(out)]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"sweep_lock.py --smoke failed:\n{result.stdout}\n{result.stderr[-3000:]}"
    # Its trials run in Ray's workers, whose output is not shown: it prints where each curriculum ended instead.
    for line in ["3 trials finished now", "lock8 jsrl seed 0: curriculum at stage", "| jsrl | 1 |", "jsrl over dqn"]:
        assert line in result.stdout, f"sweep_lock.py did not print {line!r}:\n{result.stdout}"
    assert {"report.md", "scores.csv", "curves_lock8.png"} <= {path.name for path in out.iterdir()}
    record = read_result(out, trial_key("lock8", "dqn", 0))
    assert record is not None and record["ray_node"] not in {node["NodeID"] for node in ray.nodes()}


def test_two_nodes_write_a_sweep_straight_to_an_object_store(cluster: str, tmp_path: Path, capsys):
    pytest.importorskip("moto.server")
    spec_file = tmp_path / "tiny.yml"
    spec_file.write_text(yaml.safe_dump(SPEC))
    with s3_server("cluster") as query:
        uri = f"s3://cluster/tiny{query}"
        summary = run_sweep(load_spec(spec_file), uri, quiet=True)
        assert (summary.total, summary.finished, summary.failed) == (4, 4, 0)
        results = [read_result(uri, trial_key("lock4", method, seed)) for method in ("dqn", "jsrl") for seed in (0, 1)]
        assert all(result is not None for result in results)
        assert len({result["ray_node"] for result in results}) == 2  # both nodes wrote to the bucket
        assert open_storage(uri).exists(f"{trial_key('lock4', 'jsrl', 1)}/model.zip")
        capsys.readouterr()
        assert main(["sweep", "run", str(spec_file), "--storage", uri, "--address", cluster, "--quiet"]) == 0
        assert "0 trials finished now, 4 before" in capsys.readouterr().out
        assert main(["sweep", "report", uri, "--reps", "100"]) == 0
        assert "4/4 trials complete" in capsys.readouterr().out and open_storage(uri).exists("report.md")


def test_a_failing_trial_is_retried_recorded_and_does_not_stop_the_sweep(cluster: str, tmp_path: Path):
    spec_file = tmp_path / "bad.yml"
    bad = {"env": "sb3_jsrl/CombinationLock-v0", "env_kwargs": {"no_such_kwarg": 1}}
    spec_file.write_text(yaml.safe_dump({**SPEC, "seeds": [0], "tasks": {**SPEC["tasks"], "bad": bad}}))
    storage = tmp_path / "runs"
    summary = run_sweep(load_spec(spec_file), storage, max_failures=1, quiet=True)
    assert (summary.finished, summary.failed, summary.retried) == (2, 2, 2)
    error = (Path(trial_dir(storage, "bad", "dqn", 0)) / "error.txt").read_text()
    assert "--- attempt 1" in error and "--- attempt 2" in error and "no_such_kwarg" in error
    assert read_result(storage, trial_key("lock4", "dqn", 0)) is not None


@pytest.fixture
def ctrl_c_raises() -> Iterator[None]:
    """
    SIGINT handled as in a terminal. A process started in the background (``cmd &``, ``nohup``, some CI runners)
    inherits "ignore SIGINT", Python keeps it, and ``_thread.interrupt_main()`` then does nothing.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.usefixtures("ctrl_c_raises")
def test_ctrl_c_loses_only_the_trials_in_flight_and_the_next_run_continues(cluster: str, tmp_path: Path):
    storage = tmp_path / "runs"
    busy = {**SPEC, "seeds": [0, 1, 2], "methods": {"loop": {"algo": "dqn"}}, "trial_kind": "busy", "busy_seconds": 4}
    spec_file = tmp_path / "busy.yml"
    spec_file.write_text(yaml.safe_dump(busy))

    def interrupt_when_a_trial_runs() -> None:
        while not list(storage.glob("trials/*/*/*/claim.json")):
            time.sleep(0.05)
        _thread.interrupt_main()  # what Ctrl-C does to the driver

    threading.Thread(target=interrupt_when_a_trial_runs, daemon=True).start()
    first = run_sweep(load_spec(spec_file), storage, quiet=True)
    assert first.interrupted and first.finished < 3
    assert not list(storage.glob("trials/*/*/*/claim.json"))  # the cancelled trials' claims were released
    second = run_sweep(load_spec(spec_file), storage, quiet=True)
    assert not second.interrupted and second.skipped == first.finished and second.finished == 3 - first.finished
    assert all(read_result(storage, trial_key("lock4", "loop", seed)) is not None for seed in range(3))


def test_a_run_counts_only_the_trials_it_finished_beside_another_sweep_on_the_same_storage(cluster: str, tmp_path: Path):
    """Another sweep finishes a trial after this run's scan: this run finds it done and does not count it as its own."""
    storage = tmp_path / "runs"
    busy = {**SPEC, "seeds": [0, 1, 2], "methods": {"loop": {"algo": "dqn"}}, "trial_kind": "busy", "busy_seconds": 4}
    spec = load_spec_from(tmp_path, busy)
    done: dict[str, object] = {}
    thread = threading.Thread(target=lambda: done.update(summary=run_sweep(spec, storage, max_concurrent=1, quiet=True)))
    thread.start()
    while not (Path(trial_dir(storage, "lock4", "loop", 0)) / "claim.json").exists():
        time.sleep(0.05)
    # While the run holds seed 0 (4 s) and then seed 1 (4 s more), another process runs seed 2 (4 s).
    assert execute_trial(spec.trial_config("lock4", "loop", 2), str(storage), "", owner="other")["status"] == "finished"
    thread.join()
    summary = done["summary"]
    assert (summary.finished, summary.finished_elsewhere, summary.skipped) == (2, 1, 0)
    # The spec changed: refused, then run again on request.
    changed = load_spec_from(tmp_path, {**busy, "busy_seconds": 0.5})
    with pytest.raises(ValueError, match=r"(?s)holds 3 finished trials .* busy_seconds: 4.0 -> 0.5 \(recorded -> spec\)"):
        run_sweep(changed, storage, quiet=True)
    again = run_sweep(changed, storage, quiet=True, rerun_changed=True)
    assert (again.finished, again.rerun, again.skipped) == (3, 3, 0)
    assert all(read_result(storage, trial_key("lock4", "loop", s))["config"]["busy_seconds"] == 0.5 for s in range(3))


def load_spec_from(folder: Path, raw: dict) -> object:
    path = folder / "spec.yml"
    path.write_text(yaml.safe_dump(raw))
    return load_spec(path)
