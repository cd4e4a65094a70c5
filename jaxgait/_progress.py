"""Progress bars for long work (tqdm), silenced when not wanted."""
from __future__ import annotations


def progress_bar(iterable, *, desc: str, unit: str = "it", disable: bool = False, total=None):
    from tqdm.auto import tqdm

    return tqdm(iterable, desc=desc, unit=unit, disable=disable, total=total, leave=False)
