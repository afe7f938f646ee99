"""The native-core guard (torch-free): the built core records the sha256 of the C++ sources
it was compiled from (runtime/setup.py -> _native.sources_sha256()), and
c2ftp_runtime.backends.native_stale() says when the sources on disk have changed since.
A stale core fails here with the command that rebuilds it."""
from __future__ import annotations

import hashlib
import importlib.util

import pytest

from c2ftp_runtime import backend, backend_info, backends

REBUILD = "make native` (or `pip install -e runtime/ --no-build-isolation`)"


def built():
    if importlib.util.find_spec("c2ftp_runtime._native") is None:
        pytest.skip(f"the native core was not built; build it: `{REBUILD}")
    if backends._native is None:
        pytest.skip("C2FTP_BACKEND=numpy: the native core is not loaded")
    return backends._native


def test_built_native_core_matches_the_sources_on_disk():
    built()
    stale = backends.native_stale()
    assert stale is None, f"stale native core: {stale}"
    info = backend_info()
    assert info == {"backend": "native", "stale": False, "sources_sha256": info["built_sha256"],
                    "built_sha256": backends.sources_sha256()}
    assert len(info["built_sha256"]) == 64 and backend() == "native"


def test_sources_hash_covers_every_cpp_and_hpp_by_name_and_content(tmp_path):
    (tmp_path / "b.cpp").write_bytes(b"int b;")
    (tmp_path / "a.hpp").write_bytes(b"int a;")
    (tmp_path / "notes.txt").write_bytes(b"not a source")
    want = hashlib.sha256(b"a.hpp\0int a;\0b.cpp\0int b;\0").hexdigest()
    assert backends.sources_sha256(tmp_path) == want
    (tmp_path / "b.cpp").write_bytes(b"int b; // a comment")
    assert backends.sources_sha256(tmp_path) != want
    assert backends.sources_sha256(tmp_path / "absent") is None


def test_setup_py_and_runtime_hash_the_sources_alike():
    """runtime/setup.py compiles in the hash of the same function (loaded by path)."""
    from pathlib import Path
    setup_py = Path(backends.__file__).resolve().parents[1] / "setup.py"
    if not setup_py.is_file():
        pytest.skip("an installed runtime without its setup.py")
    src = setup_py.read_text()
    head = src[:src.index("ext = Extension(")]  # the definitions, not the setup() call
    ns: dict = {"__file__": str(setup_py)}
    exec(compile(head, str(setup_py), "exec"), ns)
    assert ns["sources_sha256"](backends.NATIVE_SOURCES) == backends.sources_sha256()


class FakeNative:
    __file__ = "/somewhere/_native.so"

    def __init__(self, sha):
        self.sha = sha

    def sources_sha256(self):
        return self.sha


def test_native_stale_says_how_to_rebuild(monkeypatch):
    on_disk = backends.sources_sha256()
    if on_disk is None:
        pytest.skip("the native sources are not installed beside the package")
    monkeypatch.setattr(backends, "_native", FakeNative("0" * 64))
    msg = backends.native_stale()
    assert msg is not None and "make native" in msg and "pip install -e runtime/ --no-build-isolation" in msg
    assert backend_info() == {"backend": "native", "stale": True, "sources_sha256": on_disk, "built_sha256": "0" * 64}
    monkeypatch.setattr(backends, "_native", FakeNative(on_disk))
    assert backends.native_stale() is None and backend_info()["stale"] is False


def test_core_without_a_recorded_hash_is_stale(monkeypatch):
    if backends.sources_sha256() is None:
        pytest.skip("the native sources are not installed beside the package")
    monkeypatch.setattr(backends, "_native", type("OldNative", (), {})())
    msg = backends.native_stale()
    assert msg is not None and "records no source hash" in msg and "make native" in msg
    assert backend_info()["built_sha256"] == ""


def test_numpy_path_is_never_stale(monkeypatch):
    monkeypatch.setattr(backends, "_native", None)
    assert backends.native_stale() is None
    assert backend_info() == {"backend": "numpy", "stale": False, "sources_sha256": backends.sources_sha256(),
                              "built_sha256": None}
