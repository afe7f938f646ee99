"""Builds the optional native core (c2ftp_runtime/native) with the system C++ compiler.

Everything else is declared in pyproject.toml. When the compiler or pybind11 is missing,
the extension is skipped and c2ftp_runtime falls back to numpy (c2ftp_runtime.backend()).
Set C2FTP_NATIVE_REQUIRED=1 to make a failed build an error instead (`make native`).

The module records the sha256 of the sources it was compiled from (_native.sources_sha256();
c2ftp_runtime.backends.native_stale() compares it with the sources on disk).
"""
import hashlib
import os
from pathlib import Path

from setuptools import Extension, setup

try:
    import pybind11
    include = [pybind11.get_include(), "c2ftp_runtime/native"]
except ImportError:  # the build requirement normally provides it
    include = ["c2ftp_runtime/native"]

NATIVE = Path(__file__).resolve().parent / "c2ftp_runtime" / "native"


def sources_sha256(native_dir: Path) -> str:
    """sha256 over the sorted *.cpp and *.hpp (name, NUL, bytes, NUL each); the same
    function as c2ftp_runtime.backends.sources_sha256."""
    h = hashlib.sha256()
    for p in sorted([*native_dir.glob("*.cpp"), *native_dir.glob("*.hpp")], key=lambda p: p.name):
        h.update(p.name.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


ext = Extension(
    "c2ftp_runtime._native",
    sources=["c2ftp_runtime/native/c2ftp_core.cpp", "c2ftp_runtime/native/bindings.cpp"],
    depends=sorted(f"c2ftp_runtime/native/{p.name}" for p in NATIVE.glob("*.hpp")),
    include_dirs=include,
    define_macros=[("C2FTP_SOURCES_SHA256", f'"{sources_sha256(NATIVE)}"')],
    language="c++",
    extra_compile_args=["-std=c++17", "-O2", "-ffp-contract=off", "-fvisibility=hidden"],
    optional=os.environ.get("C2FTP_NATIVE_REQUIRED", "") not in ("1", "true", "yes"),
)

setup(ext_modules=[ext])
