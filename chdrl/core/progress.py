"""The one progress bar style of chdrl's runs, studies and seed sweeps."""

from __future__ import annotations

from tqdm.auto import tqdm


def progress_bar(total: int, enabled: bool, desc: str):
    return tqdm(total=total, disable=not enabled, desc=desc, unit="step", dynamic_ncols=True, mininterval=1.0)
