"""
The JSRL wrapper's overhead on DQN/CartPole as instruction counts (valgrind's callgrind), which, unlike seconds, do not
move with the machine's load or speed: the same run gives the same count.

Four runs of ``DQN("MlpPolicy", "CartPole-v1", learning_starts=1000)``, as in ``benchmarks/overhead.py``: plain SB3,
JSRLCallback at h = 0, at h = H with an untrained DQN as guide (its numpy forward pass on every step), and at h = H
with ``RandomGuide`` (no network). Only steps ``learning_starts`` to ``--steps`` are counted (collection is switched
on by a callback at ``learning_starts`` and off when ``learn`` returns), so imports, set-up and the warm-up without
gradient updates are left out. The ratio is plain's instructions over the run's: the speed relative to plain SB3
if every instruction cost the same. The runs differ in their episodes (an untrained guide ends CartPole's episodes
sooner than the learner's exploration does) and so in SB3's per-episode work; ``--fixed-length N`` gives every
episode N steps (CartPole's termination ignored), so that the runs differ in the wrapper's work alone. Needs
valgrind, gcc and valgrind's headers (``valgrind/callgrind.h``); each run takes several minutes under valgrind.

Run: ``python benchmarks/overhead_instructions.py [--steps 2000] [--fixed-length 50]``
"""

import argparse
import ctypes
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

KINDS = ("plain", "h0", "hH", "hH_no_network")
LEARNING_STARTS = 1000
CACHE = Path(__file__).resolve().parent / ".cache"
TOGGLE_SOURCE = "#include <valgrind/callgrind.h>\nvoid toggle(void) { CALLGRIND_TOGGLE_COLLECT; }\n"


def toggle_library() -> Path:
    """:return: a shared library whose ``toggle()`` switches callgrind's collection (built once into the cache)"""
    library = CACHE / "libcallgrind_toggle.so"
    if not library.exists():
        CACHE.mkdir(exist_ok=True)
        with tempfile.TemporaryDirectory() as folder:
            source = Path(folder) / "toggle.c"
            source.write_text(TOGGLE_SOURCE)
            built = Path(folder) / library.name
            subprocess.run(["gcc", "-shared", "-fPIC", "-O2", "-o", str(built), str(source)], check=True)
            os.replace(built, library)
    return library


def child(kind: str, steps: int, fixed_length: int | None) -> None:
    """One ``learn`` under callgrind, counted from ``LEARNING_STARTS`` on."""
    import gymnasium as gym
    import torch as th
    from overhead import build_run  # the runs of benchmarks/overhead.py, beside this script
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.env_util import make_vec_env

    toggle = ctypes.CDLL(str(toggle_library())).toggle

    class StartCounting(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps == LEARNING_STARTS:
                toggle()
            return True

    class FixedLength(gym.Wrapper):
        """Every episode ``fixed_length`` steps: CartPole's termination is ignored."""

        def reset(self, **kwargs):  # type: ignore[no-untyped-def]
            self.steps = 0
            return self.env.reset(**kwargs)

        def step(self, action):  # type: ignore[no-untyped-def]
            observation, reward, _, _, info = self.env.step(action)
            self.steps += 1
            return observation, reward, False, self.steps >= fixed_length, info

    def make(seed: int | None):  # type: ignore[no-untyped-def]
        # Inside SB3's Monitor, which would refuse a step after CartPole's own termination.
        return make_vec_env(
            lambda: FixedLength(gym.make("CartPole-v1")) if fixed_length else gym.make("CartPole-v1"), seed=seed
        )

    th.set_num_threads(1)
    horizon = {"plain": None, "h0": 0}.get(kind, 10**9)
    model, jsrl = build_run(
        DQN, make, {"learning_starts": LEARNING_STARTS}, steps, horizon, network_guide=kind != "hH_no_network"
    )
    callbacks: list[BaseCallback] = [StartCounting()] if jsrl is None else [jsrl, StartCounting()]
    model.learn(steps, callback=CallbackList(callbacks))
    toggle()
    print(f"episodes {model._episode_num}")


def count(kind: str, steps: int, fixed_length: int | None) -> tuple[int, int]:
    """:return: the instructions of steps ``LEARNING_STARTS`` to ``steps`` of this run, and its episodes in all"""
    toggle_library()
    with tempfile.TemporaryDirectory() as folder:
        result = subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                "--collect-atstart=no",
                f"--callgrind-out-file={folder}/callgrind.out",
                sys.executable,
                __file__,
                "--child",
                kind,
                "--steps",
                str(steps),
                *(["--fixed-length", str(fixed_length)] if fixed_length else []),
            ],
            capture_output=True,
            text=True,
            check=True,
        )
    instructions = re.search(r"Collected : (\d+)", result.stderr)
    episodes = re.search(r"episodes (\d+)", result.stdout)
    if instructions is None or episodes is None:
        raise RuntimeError(f"no instruction count from callgrind for {kind}:\n{result.stderr[-2000:]}")
    return int(instructions.group(1)), int(episodes.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000, help=f"environment steps per run (counted from {LEARNING_STARTS})")
    parser.add_argument(
        "--fixed-length", type=int, default=None, help="every episode this many steps (default: CartPole's own)"
    )
    parser.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS), help="which runs (plain is always one)")
    parser.add_argument("--child", choices=KINDS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.steps <= LEARNING_STARTS:
        parser.error(f"--steps must be above learning_starts ({LEARNING_STARTS}), got {args.steps}")
    if args.child is not None:
        child(args.child, args.steps, args.fixed_length)
        return
    if args.fixed_length is not None and args.fixed_length < 1:
        parser.error(f"--fixed-length must be at least 1, got {args.fixed_length}")
    counts = {}
    for kind in ["plain", *[kind for kind in args.kinds if kind != "plain"]]:
        counts[kind] = count(kind, args.steps, args.fixed_length)
        print(f"{kind}: {counts[kind][0]:,} instructions, {counts[kind][1]} episodes", flush=True)
    plain = counts["plain"][0]
    print(f"\n| run | instructions (steps {LEARNING_STARTS}-{args.steps}) | per step | ratio to plain | episodes |")
    print("| --- | --- | --- | --- | --- |")
    for kind, (instructions, episodes) in counts.items():
        per_step = instructions / (args.steps - LEARNING_STARTS)
        print(f"| {kind} | {instructions:,} | {per_step:,.0f} | {plain / instructions:.3f} | {episodes} |")


if __name__ == "__main__":
    main()
