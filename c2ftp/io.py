"""Atomic file output (the runtime's implementation, c2ftp_runtime.io)."""
from c2ftp_runtime.io import atomic_dir, atomic_write_bytes, atomic_write_json  # noqa: F401
