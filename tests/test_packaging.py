"""What a vehicle computer installs: the runtime's wheel alone (numpy + onnxruntime, the
default bundle inside, no training code, no torch), and then the training project's base
install on top of it (no torch either: `c2ftp --help` and the demo run there)."""
from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import pytest

from .conftest import ROOT

WHEEL_MAX_BYTES = 4_000_000
PIP_ENV = dict(os.environ, PIP_DISABLE_PIP_VERSION_CHECK="1")


def _run(cmd, **kw):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=PIP_ENV, **kw)


@pytest.fixture(scope="module")
def runtime_wheel(tmp_path_factory):
    d = tmp_path_factory.mktemp("wheel")
    r = _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--wheel-dir", d, ROOT / "runtime"],
             timeout=900)
    if r.returncode != 0:
        pytest.fail(f"pip wheel runtime/ failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    (whl,) = d.glob("c2ftp_runtime-*.whl")
    return whl


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory, runtime_wheel):
    """A new venv with the runtime wheel installed (its dependencies from the index)."""
    d = tmp_path_factory.mktemp("venv") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(d)], check=True, timeout=300)
    r = _run([d / "bin" / "python", "-m", "pip", "install", "--quiet", runtime_wheel], timeout=900)
    if r.returncode != 0:
        pytest.fail(f"pip install {runtime_wheel.name} failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
    return d


def _installed(venv) -> set[str]:
    r = _run([venv / "bin" / "python", "-m", "pip", "list", "--format=freeze"], timeout=120, check=True)
    return {line.split("==")[0].lower() for line in r.stdout.splitlines()}


def test_wheel_is_small_and_holds_the_runtime_and_its_bundle_only(runtime_wheel):
    assert runtime_wheel.stat().st_size <= WHEEL_MAX_BYTES, runtime_wheel.stat().st_size
    names = zipfile.ZipFile(runtime_wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"c2ftp_runtime"}, tops  # no c2ftp, c2ftp_export, tests
    for f in ("manifest.json", "coarse.onnx", "context.onnx", "estimator.onnx"):
        assert f"c2ftp_runtime/bundles/c2ftp-edge/{f}" in names
    assert any(n.startswith("c2ftp_runtime/_native") and n.endswith(".so") for n in names)
    assert "c2ftp_runtime/cli.py" in names
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    requires = [ln for ln in zipfile.ZipFile(runtime_wheel).read(meta).decode().splitlines()
                if ln.startswith("Requires-Dist:") and "extra ==" not in ln]
    assert sorted(r.split()[1].split(">")[0].split("=")[0].lower() for r in requires) == ["numpy", "onnxruntime"]


def test_runtime_alone_predicts_and_inspects_the_shipped_bundle(fresh_venv, tmp_path):
    names = _installed(fresh_venv)
    assert "torch" not in names and "c2ftp" not in names
    assert {"c2ftp-runtime", "numpy", "onnxruntime"} <= names
    site = next((fresh_venv / "lib").glob("python*/site-packages"))
    assert not (site / "c2ftp").exists() and not (site / "c2ftp_export").exists()
    exe = fresh_venv / "bin" / "c2ftp-runtime"
    r = _run([exe, "inspect"], timeout=300, cwd=tmp_path)
    assert r.returncode == 0 and "OK" in r.stdout, r.stdout + r.stderr
    # three seconds of the embedded NGSIM sample as an integrator's track CSV
    lines = (ROOT / "c2ftp" / "assets" / "ngsim_us101_sample.csv").read_text().splitlines()
    head = lines[0].split(",")
    ti = head.index("t_s")
    rows = [ln for ln in lines[1:] if 296.9 < float(ln.split(",")[ti]) <= 300.0 + 1e-6]
    (tmp_path / "scene.csv").write_text("\n".join([lines[0]] + rows) + "\n")
    r = _run([exe, "predict", "--input", "scene.csv", "--out", "p.json", "--steps", "3"], timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    import json
    out = json.loads((tmp_path / "p.json").read_text())
    assert len(out["targets"]) >= 5 and len(out["targets"][0]["trajectories_xy_m"]) == 20
    r = _run([fresh_venv / "bin" / "python", "-c", "import c2ftp_runtime as r; print(r.backend())"], timeout=120)
    assert r.stdout.strip() == "native"
    r = _run([exe, "predict", "--input", "nope.csv", "--out", "p.json"], timeout=120, cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "nope.csv" in r.stderr


def test_training_project_base_install_has_no_torch(fresh_venv, tmp_path):
    """c2ftp (no extras) on top of the runtime: --help, a clear message for training, the demo."""
    r = _run([fresh_venv / "bin" / "python", "-m", "pip", "install", "--quiet", "--no-deps", ROOT], timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    names = _installed(fresh_venv)
    assert "torch" not in names and "c2ftp" in names
    exe = fresh_venv / "bin" / "c2ftp"
    r = _run([exe, "--help"], timeout=120)
    assert r.returncode == 0 and "prepare" in r.stdout and "demo" in r.stdout
    r = _run([exe, "train", "coarse", "--data", "x", "--out", "y"], timeout=120)
    assert r.returncode != 0 and "c2ftp[train]" in r.stderr
    r = _run([exe, "demo", "--repeats", "2", "--out", tmp_path / "demo"], timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "minADE" in r.stdout and "paper: 269 ms" in r.stdout
    assert (tmp_path / "demo" / "demo.json").exists()
