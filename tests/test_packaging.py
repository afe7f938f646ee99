"""The base install is the runtime only: no torch, and `c2ftp --help` / the demo run there."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from c2ftp_runtime import DEFAULT_BUNDLE

from .conftest import ROOT


@pytest.fixture(scope="module")
def base_venv(tmp_path_factory):
    d = tmp_path_factory.mktemp("basevenv") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(d)], check=True, timeout=300)
    py = d / "bin" / "python"
    r = subprocess.run([str(py), "-m", "pip", "install", "--quiet", str(ROOT)], capture_output=True,
                       text=True, timeout=900, env=dict(os.environ, PIP_DISABLE_PIP_VERSION_CHECK="1"))
    if r.returncode != 0:
        pytest.fail(f"pip install . failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return d


def test_base_install_has_no_torch(base_venv):
    r = subprocess.run([str(base_venv / "bin" / "python"), "-m", "pip", "list", "--format=freeze"],
                       capture_output=True, text=True, check=True)
    names = {line.split("==")[0].lower() for line in r.stdout.splitlines()}
    assert "torch" not in names and "onnxruntime" in names and "numpy" in names
    assert "c2ftp" in names


def test_help_and_demo_run_without_torch(base_venv, tmp_path):
    exe = base_venv / "bin" / "c2ftp"
    r = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "prepare" in r.stdout and "demo" in r.stdout
    r = subprocess.run([str(exe), "train", "coarse", "--data", "x", "--out", "y"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode != 0 and "c2ftp[train]" in r.stderr
    if not (DEFAULT_BUNDLE / "manifest.json").exists():
        pytest.skip("no shipped bundle in c2ftp/assets/c2ftp-edge yet")
    r = subprocess.run([str(exe), "demo", "--repeats", "2", "--out", str(tmp_path / "demo")],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "minADE" in r.stdout and "paper: 269 ms" in r.stdout
    assert (tmp_path / "demo" / "demo.json").exists()
