"""Progress bars: a tqdm bar on stderr, or a stand-in that draws nothing.

Used by the sweep engines, gain tuning and ``planarm reproduce``; the caller
decides whether a bar is wanted (usually: stderr is a terminal).
"""

from __future__ import annotations

import sys


class NoBar:
    """Takes a tqdm bar's calls and draws nothing."""

    def update(self, n=1):
        pass

    def set_postfix_str(self, s="", refresh=True):
        pass

    def close(self):
        pass


def progress_bar(total, desc, *, enabled=True, **options):
    """A tqdm bar on stderr counting to ``total`` when ``enabled``, else a :class:`NoBar`.

    ``options`` go to :class:`tqdm.tqdm` (``unit``, ``leave``, ``smoothing``, ...).
    """
    if not enabled:
        return NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, **options)
