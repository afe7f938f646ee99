"""Builds the optional native core (c2ftp_runtime/native) with the system C++ compiler.

Everything else is declared in pyproject.toml. When the compiler or pybind11 is missing,
the extension is skipped and c2ftp_runtime falls back to numpy (c2ftp_runtime.backend()).
"""
from setuptools import Extension, setup

try:
    import pybind11
    include = [pybind11.get_include(), "c2ftp_runtime/native"]
except ImportError:  # the build requirement normally provides it
    include = ["c2ftp_runtime/native"]

ext = Extension(
    "c2ftp_runtime._native",
    sources=["c2ftp_runtime/native/c2ftp_core.cpp", "c2ftp_runtime/native/bindings.cpp"],
    include_dirs=include,
    language="c++",
    extra_compile_args=["-std=c++17", "-O2", "-ffp-contract=off", "-fvisibility=hidden"],
    optional=True,
)

setup(ext_modules=[ext])
