"""Builds the optional native core (c2ftp_runtime/native) with the system C++ compiler.

Everything else is declared in pyproject.toml. When the compiler or pybind11 is missing,
the extension is skipped and c2ftp_runtime falls back to numpy (c2ftp_runtime.backend()).
Set C2FTP_NATIVE_REQUIRED=1 to make a failed build an error instead (`make native`).

The module records the sha256 of the sources it was compiled from (_native.sources_sha256();
c2ftp_runtime.backends.native_stale() compares it with the sources on disk).
"""
import importlib.util
import os
from pathlib import Path

from setuptools import Extension, setup

try:
    import pybind11
    include = [pybind11.get_include(), "c2ftp_runtime/native"]
except ImportError:  # the build requirement normally provides it
    include = ["c2ftp_runtime/native"]

HERE = Path(__file__).resolve().parent
NATIVE = HERE / "c2ftp_runtime" / "native"
# the runtime's own hash function (c2ftp_runtime/_sources.py, stdlib only), loaded by path:
# the package itself is not importable while it is being built
_spec = importlib.util.spec_from_file_location("_c2ftp_sources", HERE / "c2ftp_runtime" / "_sources.py")
_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_mod)
sources_sha256 = _mod.sources_sha256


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
