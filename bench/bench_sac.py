"""Benchmark: chdrl SAC vs Stable-Baselines3 SAC, env steps/s of the training phase on Hopper-v5.

Same settings for both: batch 256, [256, 256] MLPs, one gradient step per env step, after a random
warm-up of W steps (not timed). Rounds alternate A/B; each prints steps/s and the ratio chdrl / SB3.
SB3 runs at its default torch thread count; each chdrl ``--config`` names its top-level recipe keys
(``threads``, ``flush_denormal``; unnamed ones take the recipe defaults, ``threads: auto``,
``flush_denormal: true``) and SAC recipe keys (several configs are timed in the same rounds).
``recipe=PATH`` in a config takes the network and SAC keys of a shipped recipe instead (e.g. the paper's
sizes of ``recipes/sac_hopper.yaml``: V network, (400, 300), batch 100, ``compile: default``); the bench
then sets only the budget, the warm-up and the evaluation.
Each measurement runs in a fresh Python process, so none inherits another's thread pool, denormal flags
or compiled graphs (``--in-process``, for a smoke run, measures in this one: its figures are not comparable).
The chdrl SAC is twin-Q SAC v2 (SB3's algorithm) by default; ``--variant value`` for the paper's reference SAC
with a V network.

    pip install -e '.[bench]'
    python bench/bench_sac.py --steps 3000 --rounds 3 --config 'bf16:precision=bfloat16' \
        --config 'bf16-t2:threads=2,precision=bfloat16'
    python bench/bench_sac.py --steps 2000 --rounds 3 --config 'shipped-paper:recipe=recipes/sac_hopper.yaml' \
        --config 'shipped-sb3-sizes:compile=default'
    python bench/bench_sac.py --quick          # smoke run
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from chdrl.config import validate_recipe  # noqa: E402
from chdrl.coop.run import Run  # noqa: E402
from chdrl.core.runlog import RunLog  # noqa: E402


def sb3_steps_per_s(env_id: str, warmup: int, steps: int, seed: int, flush_denormal: bool = False) -> float:
    import gymnasium as gym
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger

    torch.set_flush_denormal(flush_denormal)
    torch.set_num_threads(DEFAULT_THREADS)
    model = SAC(
        "MlpPolicy",
        gym.make(env_id),
        batch_size=256,
        learning_starts=warmup,
        train_freq=1,
        gradient_steps=1,
        buffer_size=warmup + steps + 1,
        policy_kwargs={"net_arch": [256, 256]},
        seed=seed,
        verbose=0,
    )
    # no log folder: SB3's own logger makes an empty SB3-<time> folder in the temp dir at every learn()
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(warmup)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def chdrl_steps_per_s(
    env_id: str, warmup: int, steps: int, seed: int, variant: str, top_keys: dict, sac_keys: dict
) -> float:
    sac_keys = dict(sac_keys)  # (a config is measured once per round: its keys stay as parsed)
    if "recipe" in sac_keys:
        recipe = _shipped_recipe(sac_keys.pop("recipe"), env_id, warmup, steps, seed, top_keys, sac_keys)
    else:
        recipe = _bench_recipe(env_id, warmup, steps, seed, variant, top_keys, sac_keys)
    with tempfile.TemporaryDirectory() as tmp:
        log = RunLog(recipe, root=tmp)
        Run(recipe, log, progress=False).train()
        log.close()
        wall = dict(
            tuple(map(float, line.split(",")))
            for line in (log.dir / "scalars/coop/wall_time_s.csv").read_text().split()
        )
        return steps / (wall[warmup + steps] - wall[warmup])


def _timing_sections(warmup: int, steps: int) -> dict:
    """Scored once after the random warm-up and once at the end: the timed span has no evaluation in it."""
    return {
        "eval": {"episodes": 1},
        "memory": {"global_capacity": warmup + steps + 1, "use_local": False},
        "checkpoint": {"every": None},
        "coop": {"global_agent": "sac", "warmup_steps": warmup, "iteration_steps": steps},
    }


def _shipped_recipe(path: str, env_id: str, warmup: int, steps: int, seed: int, top_keys: dict, sac_keys: dict):
    """A shipped single-SAC recipe as it is, but for the budget, the warm-up and the evaluation."""
    from chdrl.config import load_recipe

    raw = load_recipe(path).to_dict()
    (name,) = raw["agents"]
    raw["agents"] = {"sac": {**raw["agents"][name], "random_steps": warmup, "update_after": warmup // 2, **sac_keys}}
    raw.update(
        {
            "name": "bench_sac",
            "env": env_id,
            "seed": seed,
            "total_steps": warmup + steps,
            **top_keys,
            **_timing_sections(warmup, steps),
        }
    )
    return validate_recipe(raw)


def _bench_recipe(env_id: str, warmup: int, steps: int, seed: int, variant: str, top_keys: dict, sac_keys: dict):
    return validate_recipe(
        {
            "name": "bench_sac",
            "env": env_id,
            "seed": seed,
            "total_steps": warmup + steps,
            **top_keys,
            "network": {"hidden": [256, 256]},
            **_timing_sections(warmup, steps),
            "agents": {
                "sac": {
                    "type": "sac",
                    "variant": variant,
                    "batch_size": 256,
                    "random_steps": warmup,
                    # updates start halfway through the untimed warm-up: a torch.compile happens there
                    "update_after": warmup // 2,
                    **sac_keys,
                }
            },
        }
    )


DEFAULT_THREADS = torch.get_num_threads()
TOP_LEVEL_KEYS = ("threads", "flush_denormal")


def parse_config(text: str) -> tuple[str, dict, dict]:
    """``NAME:threads=2,precision=bfloat16,...`` -> (name, top-level recipe keys, SAC recipe keys)."""
    name, _, body = text.partition(":")
    keys = {}
    for item in filter(None, body.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            sys.exit(f"bench_sac: --config {text!r}: {item!r} is not KEY=VALUE")
        keys[key] = yaml.safe_load(value)
    top = {k: keys.pop(k) for k in TOP_LEVEL_KEYS if k in keys}  # unnamed: the recipe defaults
    return name or "chdrl", top, keys


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--warmup", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument(
        "--variant",
        default="twin_q",
        choices=["value", "twin_q"],
        help="twin_q is SB3's algorithm (SAC v2); value is the paper's reference SAC",
    )
    ap.add_argument(
        "--config",
        action="append",
        default=None,
        metavar="NAME:KEY=VALUE,...",
        help="a chdrl configuration to time (repeatable): threads=N, flush_denormal=B and SAC recipe keys, e.g. "
        "'fast:threads=2,precision=bfloat16,frames_per_batch=10'; default: the recipe defaults",
    )
    ap.add_argument(
        "--sb3-ftz",
        action="store_true",
        help="also time SB3 with denormals flushed (torch.set_flush_denormal), a reference for flush_denormal",
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument(
        "--in-process",
        action="store_true",
        help="measure in this process, not in a fresh one each (a smoke run: the measurements then share one "
        "process's thread pool, denormal flag and imports, so their figures are not comparable)",
    )
    ap.add_argument("--measure", nargs=2, metavar=("RUN", "SEED"), help=argparse.SUPPRESS)  # one child run
    args = ap.parse_args()
    if args.quick:
        args.warmup, args.steps, args.rounds = 300, 100, 1
    configs = [parse_config(c) for c in (args.config or ["chdrl:"])]

    def rate_here(run: str, seed: int) -> float:
        if run in ("sb3", "sb3-ftz"):
            return sb3_steps_per_s(args.env, args.warmup, args.steps, seed, flush_denormal=run == "sb3-ftz")
        _, top, keys = next(c for c in configs if c[0] == run)
        return chdrl_steps_per_s(args.env, args.warmup, args.steps, seed, args.variant, top, keys)

    if args.measure:
        print(f"RATE {rate_here(args.measure[0], int(args.measure[1]))}")
        return
    print(
        f"# {time.strftime('%Y-%m-%d')} {platform.machine()}, torch {torch.__version__}, {args.env}, "
        f"warm-up {args.warmup}, {args.steps} timed steps, chdrl variant {args.variant}, SB3 threads {DEFAULT_THREADS}"
        + (" (in one process: a smoke run, not comparable figures)" if args.in_process else "")
    )
    for name, top, keys in configs:
        shown = ", ".join(f"{k} {v}" for k, v in top.items()) or "threads auto, flush_denormal true (defaults)"
        print(f"#   {name}: {shown}, SAC keys {keys or 'defaults'}")
    runs = [("sb3", None, None)] + ([("sb3-ftz", None, None)] if args.sb3_ftz else []) + configs
    forwarded = [a for a in sys.argv[1:] if a not in ("--quick", "--in-process")] + (
        ["--warmup", str(args.warmup), "--steps", str(args.steps)] if args.quick else []
    )

    def measure(name: str, seed: int) -> float:
        if args.in_process:
            return rate_here(name, seed)
        out = subprocess.run(
            [sys.executable, __file__, *forwarded, "--measure", name, str(seed)], capture_output=True, text=True
        )
        rate = [line for line in out.stdout.splitlines() if line.startswith("RATE ")]
        if out.returncode or not rate:
            sys.exit(f"bench_sac: the {name} run failed:\n{out.stderr[-3000:]}")
        return float(rate[-1].split()[1])

    rates = {name: [] for name, _, _ in runs}
    for r in range(args.rounds):
        for name, _, _ in runs if r % 2 == 0 else runs[::-1]:  # alternate who goes first
            rates[name].append(measure(name, r))
        print(
            f"round {r}: "
            + ", ".join(f"{n} {v[-1]:.1f}" for n, v in rates.items())
            + " steps/s; ratios "
            + ", ".join(f"{n} {v[-1] / rates['sb3'][-1]:.2f}" for n, v in rates.items() if n != "sb3"),
            flush=True,
        )
    sb3 = statistics.median(rates["sb3"])
    for name, v in rates.items():
        print(
            f"median {name:>12s}: {statistics.median(v):6.1f} steps/s"
            + ("" if name == "sb3" else f", ratio chdrl/sb3 {statistics.median(v) / sb3:.2f}")
        )


if __name__ == "__main__":
    main()
