"""Optional dependencies: a clear exit naming the extra to install when one is missing."""
from __future__ import annotations


class MissingExtra(SystemExit):
    pass


def need_torch(what: str) -> None:
    try:
        import torch  # noqa: F401
    except ImportError:
        raise MissingExtra(f"c2ftp {what} needs PyTorch, which the base (runtime-only) install "
                           "does not include: pip install 'c2ftp[train]'") from None
