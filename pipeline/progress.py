"""One progress bar for every long command; silent when output is not a terminal or when disabled."""
import sys

from tqdm import tqdm


def progress(total=None, desc=None, unit="it", disable=False):
    return tqdm(total=total, desc=desc, unit=unit, disable=disable or not sys.stderr.isatty(),
                leave=False, dynamic_ncols=True)
