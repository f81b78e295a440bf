"""
A sweep and its report: examples/sweep_lock.yml (DQN alone, with JSRL, with JSRL-Random on the 8-step lock, 3 seeds)
run on Ray through the Python API, then reported with rliable (IQM and 95% bootstrap CIs, docs/sweep.md).

The same as ``sb3-jsrl sweep run examples/sweep_lock.yml --storage DIR`` then ``sb3-jsrl sweep report DIR``. The
trials run in Ray's workers, so their curricula are not printed as they go; the script prints the progress line, where
each JSRL trial's curriculum ended (from its jsrl_state.json), and the report's table. Finished trials are skipped when
the script runs again with the same ``--out`` (the storage); the report (report.md, scores.csv, curves_lock8.png,
profiles.png) is written there. Needs the ``sweep`` extra (ray[tune], rliable, matplotlib, pandas, pyyaml).
Run: ``python examples/sweep_lock.py [--out DIR] [--address HOST:PORT]`` (default: Ray embedded on this machine), or
``--smoke`` (one seed, 300 steps per trial, 200 bootstrap resamples; mostly Ray's start).
"""

import argparse
import json
import tempfile
from pathlib import Path

import yaml

from sb3_jsrl.common.jsrl_state import passed_stages
from sb3_jsrl.sweep import open_storage, run_sweep, spec_from_dict, trial_key
from sb3_jsrl.sweep.report import write_report

SPEC = Path(__file__).resolve().parent / "sweep_lock.yml"
CACHE = Path(__file__).resolve().parent / ".cache"  # git-ignored


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=None, help=f"the sweep's storage (default {CACHE / 'sweep_lock'})")
    parser.add_argument("--smoke", action="store_true", help="one seed, 300 steps per trial, in a new temporary folder")
    parser.add_argument("--address", default=None, help="a running Ray cluster: auto or HOST:PORT (default: embedded Ray)")
    args = parser.parse_args()
    raw = yaml.safe_load(SPEC.read_text())
    if args.smoke:
        raw.update(budget=300, eval={"freq": 100, "episodes": 2}, seeds=[0])
        for method in raw["methods"].values():
            method["hyperparams"]["learning_starts"] = 50
            if "eval_freq" in method.get("jsrl", {}):
                method["jsrl"]["eval_freq"] = 100
    storage = Path(args.out or (tempfile.mkdtemp(prefix="sb3_jsrl_sweep_") if args.smoke else CACHE / "sweep_lock"))
    # A smoke run's spec is not the file's: its trials record no path, so their commands do not claim to reproduce it.
    spec = spec_from_dict(raw, base_dir=SPEC.parent, path=None if args.smoke else str(SPEC))

    summary = run_sweep(spec, storage, address=args.address)
    print(f"{summary.finished} trials finished now, {summary.skipped} before, {summary.failed} failed (storage {storage})")
    for task, method, seed in spec.cells():
        text = open_storage(storage).read_text(f"{trial_key(task, method, seed)}/jsrl_state.json")
        state = (json.loads(text) if text is not None else None) or {}  # null for plain DQN
        if state.get("strategy") == "curriculum":
            curriculum = state["curriculum"]
            passed = ", ".join(f"stage {stage} at {step}" for stage, step in passed_stages(curriculum)) or "none"
            last = len(curriculum["horizons"]) - 1
            print(f"{task} {method} seed {seed}: curriculum at stage {curriculum['stage']} of {last}; passed: {passed}")
    print(write_report(storage, reps=200 if args.smoke else 2000))  # a smoke run's intervals need not be tight


if __name__ == "__main__":
    main()
