"""Progress bars: tqdm when installed (the train extra), else a plain stderr counter."""
from __future__ import annotations

import sys


class _Plain:
    def __init__(self, total=None, desc="", **_):
        self.total, self.desc, self.n = total, desc, 0

    def update(self, n=1):
        self.n += n
        if self.total:
            sys.stderr.write(f"\r{self.desc}: {self.n}/{self.total}")
            sys.stderr.flush()

    def set_postfix_str(self, s):
        pass

    def close(self):
        if self.total:
            sys.stderr.write("\n")

    def __enter__(self):
        return self

    def __exit__(self, *a):
        self.close()


def progress(total=None, desc="", disable=False, **kw):
    if disable:
        return _Plain(total=None, desc=desc)
    try:
        from tqdm import tqdm
        return tqdm(total=total, desc=desc, dynamic_ncols=True, **kw)
    except ImportError:
        return _Plain(total=total, desc=desc)
