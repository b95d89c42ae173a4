"""Progress bars of long jobs, on stderr (tqdm): every command that flies shows one."""
from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str):
    """A tqdm bar of ``total`` steps on stderr, shown after half a second (quieter when not a terminal).

    Parameters
    ----------
    total : number of steps the job will report through ``update``.
    desc : the label in front of the bar.
    """
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", delay=0.5, mininterval=0.5 if sys.stderr.isatty() else 5.0,
                file=sys.stderr, leave=False)
