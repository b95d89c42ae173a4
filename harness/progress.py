"""Progress bars of long jobs, on stderr (tqdm): every command that flies shows one, and so does every later
phase of a command (comparing, writing, plotting, linearising) that can take more than a second or two.

A bar appears only once its job has run for half a second, so a phase that turns out quick stays silent.
"""
from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str, unit: str = "step", average: bool = False, enabled: bool = True):
    """A tqdm bar of ``total`` steps on stderr, shown after half a second (quieter when not a terminal),
    with the elapsed time and the estimate of the time left.

    Parameters
    ----------
    total : number of steps the job will report through ``update``.
    desc : the label in front of the bar.
    unit : what one step is ("step" of a flight, "stage", "case", "plot"...), shown in the rate.
    average : estimate the time left from the average rate since the start instead of the recent one: for
        steps of uneven length (training stages of 2 to 14 cycles), and for a job that calls ``update(0)``
        between steps to keep the elapsed time ticking, which would upset the recent rate.
    enabled : False gives a bar that shows nothing (its ``update`` and ``set_postfix_str`` do nothing), for a caller
        whose progress is optional.
    """
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, delay=0.5, mininterval=0.5 if sys.stderr.isatty() else 5.0,
                file=sys.stderr, leave=False, smoothing=0.0 if average else 0.3, disable=not enabled)
