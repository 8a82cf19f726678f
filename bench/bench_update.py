"""Benchmark: the SAC update alone (sample a batch + one gradient step), chdrl's modes against SB3's.

No env: both replay a buffer of random Hopper-v5-shaped transitions (batch 256, [256, 256] MLPs, twin-Q
SAC v2 unless ``--variant value``). Modes are chdrl SAC configs (``impl``, ``precision``, ``compile``,
``fused_adam``); rounds are interleaved so machine noise hits all modes alike. This is where the
defaults in ``SACConfig`` come from (see bench/RESULTS.md).

    python bench/bench_update.py --threads 1 --rounds 3
    python bench/bench_update.py --modes torchrl,lean,lean+bf16 --threads 2
    python bench/bench_update.py --sizes paper --variant value --modes lean,lean+compile --threads 1 --no-sb3
    python bench/bench_update.py --quick      # smoke run
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from chdrl.config import validate_recipe  # noqa: E402
from chdrl.memory import TRANSITION_KEYS, LocalGlobalMemory  # noqa: E402
from chdrl.runtime.setup import build_agents  # noqa: E402

# mode name -> SACConfig keys
MODES = {
    "torchrl": {"impl": "torchrl", "fused_adam": False},
    "torchrl+fused": {"impl": "torchrl"},
    "lean+foreach": {"fused_adam": False},
    "lean": {},
    "lean+bf16": {"precision": "bfloat16"},
    "lean+compile": {"compile": "default"},
    "lean+compile+bf16": {"compile": "default", "precision": "bfloat16"},
    # the same, compiled without chdrl's inductor CPU bool-mask fix (chdrl/core/compat.py): built and warmed
    # first, before any other mode installs the fix, with inductor's caches off so nothing is shared
    "lean+compile-nofix": {"compile": "default"},
    "lean+compile+bf16-nofix": {"compile": "default", "precision": "bfloat16"},
}
OBS, ACT = 11, 3  # Hopper-v5


def _fill(memory, n: int, seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    term = torch.rand(n, 1, generator=g) < 0.01
    memory.add_transitions(
        TensorDict(
            {  # (transitions of many episodes: global memory, as a warm-up fills it)
                "observation": torch.randn(n, OBS, generator=g),
                "action": torch.rand(n, ACT, generator=g) * 2 - 1,
                "next": {
                    "observation": torch.randn(n, OBS, generator=g),
                    "reward": torch.randn(n, 1, generator=g),
                    "terminated": term,
                    "done": term,
                    "truncated": torch.zeros(n, 1, dtype=torch.bool),
                },
            },
            [n],
        )
    )


class Chdrl:
    def __init__(self, mode: str, variant: str, hidden: list[int], batch: int, threads: int, fill: int, warmup: int):
        recipe = validate_recipe(
            {
                "name": "bench_update",
                "env": "Hopper-v5",
                "seed": 0,
                "total_steps": 1,
                "threads": threads,
                "network": {"hidden": hidden},
                "agents": {
                    "sac": {
                        "type": "sac",
                        "variant": variant,
                        "batch_size": batch,
                        **MODES[mode],
                        # TorchRL's SACLoss (V variant) trains each Q on half of the batch
                        **({"q_batch": "halves"} if MODES[mode].get("impl") == "torchrl" else {}),
                    }
                },
            }
        )
        torch.manual_seed(0)
        nofix = mode.endswith("-nofix")
        if nofix:
            import chdrl.agents.sac as sac_module

            install, sac_module.fast_inductor_bool_masks = sac_module.fast_inductor_bool_masks, lambda: False
        try:
            self.agent = build_agents(recipe)["sac"]
        finally:
            if nofix:
                sac_module.fast_inductor_bool_masks = install
        if nofix:  # a backend of its own, so dynamo does not hand this graph to the fixed mode (or back)
            self.agent._forward = torch.compile(self.agent.loss, options={"cpp.enable_kernel_profile": False})
        self.memory = LocalGlobalMemory(
            global_capacity=fill + 1,
            local_capacity=1,
            p_local=0.0,
            min_local=1,
            batch_size=batch,
            use_local=False,
            seed=0,
            keys=TRANSITION_KEYS,
        )
        _fill(self.memory, fill, 0)
        torch.set_num_threads(threads)
        self.updates(warmup)  # warm-up (and compilation) outside the timed rounds

    def updates(self, n: int) -> None:
        for _ in range(n):
            self.agent.learn(self.memory.sample())


class SB3:
    def __init__(self, hidden: list[int], batch: int, fill: int):
        import gymnasium as gym
        from stable_baselines3 import SAC
        from stable_baselines3.common.logger import Logger

        self.model = SAC(
            "MlpPolicy",
            gym.make("Hopper-v5"),
            batch_size=batch,
            learning_starts=fill,
            buffer_size=fill + 1,
            policy_kwargs={"net_arch": hidden},
            seed=0,
            verbose=0,
        )
        self.model.set_logger(Logger(folder=None, output_formats=[]))  # no empty SB3-<time> folder in the temp dir
        self.model.learn(fill)  # random actions into its buffer, no update yet
        self.model._setup_learn(1, reset_num_timesteps=False)

    def updates(self, n: int) -> None:
        self.model.train(gradient_steps=n, batch_size=self.model.batch_size)


def rate(bench, n: int, threads: int) -> float:
    torch.set_num_threads(threads)
    start = time.perf_counter()
    bench.updates(n)
    return n / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--modes", default="torchrl,torchrl+fused,lean+foreach,lean,lean+bf16")
    ap.add_argument("--variant", default="twin_q", choices=["twin_q", "value"])
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads for the chdrl modes")
    ap.add_argument(
        "--sb3-threads",
        type=int,
        default=torch.get_num_threads(),
        help="torch threads for SB3 (default: torch's default here)",
    )
    ap.add_argument("--no-sb3", action="store_true")
    ap.add_argument("--updates", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument(
        "--sizes",
        default="sb3",
        choices=["sb3", "paper"],
        help="sb3: [256, 256], batch 256; paper: the reference SAC's (400, 300), batch 100",
    )
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    hidden, batch, fill = ([256, 256], 256, 20_000) if args.sizes == "sb3" else ([400, 300], 100, 20_000)
    if args.quick:
        args.updates, args.rounds, hidden, batch, fill = 5, 1, [16, 16], 32, 500
    modes = [m for m in args.modes.split(",") if m]
    if any(m.endswith("-nofix") for m in modes):  # no inductor / AOT-autograd cache shared across modes
        import torch._functorch.config as functorch_config
        import torch._inductor.config as inductor_config

        inductor_config.fx_graph_cache = False
        functorch_config.enable_autograd_cache = False
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        sys.exit(f"bench_update: unknown mode(s) {unknown}; choose from {sorted(MODES)}")
    print(
        f"# {time.strftime('%Y-%m-%d')} {platform.machine()} {platform.processor() or ''}, torch {torch.__version__}, "
        f"SAC {args.variant}, batch {batch}, hidden {hidden}, {args.updates} updates per round, "
        f"chdrl threads {args.threads}, SB3 threads {args.sb3_threads}"
    )
    warmup = max(3, args.updates // 10)
    # "-nofix" modes compile (in their warm-up) before any other mode installs the fix
    benches = {
        m: Chdrl(m, args.variant, hidden, batch, args.threads, fill, warmup)
        for m in sorted(modes, key=lambda m: not m.endswith("-nofix"))
    }
    benches = {m: benches[m] for m in modes}
    threads = {m: args.threads for m in modes}
    if not args.no_sb3:
        benches["sb3"], threads["sb3"] = SB3(hidden, batch, fill), args.sb3_threads
        torch.set_num_threads(threads["sb3"])
        benches["sb3"].updates(warmup)
    results = {name: [] for name in benches}
    for r in range(args.rounds):
        order = list(benches) if r % 2 == 0 else list(reversed(benches))
        for name in order:
            results[name].append(rate(benches[name], args.updates, threads[name]))
        print(f"round {r}: " + ", ".join(f"{n} {results[n][-1]:.1f}" for n in benches), flush=True)
    med = {n: statistics.median(v) for n, v in results.items()}
    base = med.get("sb3")
    for n, v in med.items():
        extra = f"  x{v / base:.2f} SB3" if base else ""
        print(f"median {n:>20s}: {v:7.1f} updates/s{extra}")


if __name__ == "__main__":
    main()
