"""What a run ran on: CPU, its float kernels and the library versions (``summary.json``'s ``machine``).

A seed reproduces bit for bit only on the same CPU kind and versions: PyTorch's float kernels (MKL,
oneDNN, SLEEF) sum in CPU-dependent orders, e.g. AMD EPYC and Intel Xeon round some matmuls differently.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from pathlib import Path

PACKAGES = ("torch", "torchrl", "tensordict", "gymnasium", "mujoco", "numpy")


def _cpuinfo(field: str) -> str | None:
    """The value of the first ``field`` line of ``/proc/cpuinfo`` (Linux; the whole key, so ``model`` is not
    ``model name``), or None."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text(errors="replace").splitlines():
            key, sep, value = line.partition(":")
            if sep and key.strip().lower() == field:
                return value.strip()
    return None


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else what ``platform`` says)."""
    return _cpuinfo("model name") or platform.processor() or platform.machine()


def cpu_generation() -> dict[str, str]:
    """``cpu_family`` and ``cpu_model_number`` from ``/proc/cpuinfo`` (empty elsewhere): the model name alone does
    not tell CPU kinds apart (two AMD EPYC generations, both with AVX2 kernels, differ in speed: docs/development.md)."""
    found = {"cpu_family": _cpuinfo("cpu family"), "cpu_model_number": _cpuinfo("model")}
    return {k: v for k, v in found.items() if v is not None}


def cpu_kind(machine: dict) -> str | None:
    """A run's CPU kind from its ``machine`` record: the model name, the family and model number where the run
    recorded them, and the float kernels, e.g. ``AMD EPYC family 25 model 1 (AVX2)``; None: no CPU recorded."""
    if not machine.get("cpu"):
        return None
    generation = ""
    if machine.get("cpu_family") is not None:
        generation = f" family {machine['cpu_family']} model {machine.get('cpu_model_number', '?')}"
    return f"{machine['cpu']}{generation} ({machine.get('cpu_capability', '?')})"


def same_cpu_kind(a: dict, b: dict) -> bool | None:
    """Whether two ``machine`` records name one CPU kind, on what both recorded (the family and model number only
    where both have them: earlier runs recorded the model name and kernels alone); None: one recorded no CPU."""
    if not a.get("cpu") or not b.get("cpu"):
        return None
    keys = ["cpu", "cpu_capability"] + (
        ["cpu_family", "cpu_model_number"] if "cpu_family" in a and "cpu_family" in b else []
    )
    return all(a.get(k) == b.get(k) for k in keys)


def native_bfloat16() -> bool:
    """The CPU computes bfloat16 itself (AVX512-BF16 or AMX); elsewhere oneDNN emulates it, slower than float32."""
    flags = (_cpuinfo("flags") or "").split()
    return "avx512_bf16" in flags or "amx_bf16" in flags


def package_versions(names) -> dict[str, str]:
    """Each installed distribution's version, or "not installed"."""
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine_info() -> dict[str, str]:
    import torch

    out = {
        "cpu": cpu_model(),
        **cpu_generation(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "native_bfloat16": str(native_bfloat16()).lower(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
    return {**out, **package_versions(PACKAGES)}
