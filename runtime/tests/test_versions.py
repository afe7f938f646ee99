"""The manifest's format version (torch-free): one major version is read, older and newer
majors are refused, any minor of the same major loads (manifest.check_version)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from c2ftp_runtime import FORMAT_VERSION, BundleError, load_manifest
from c2ftp_runtime.manifest import check_version

from bundle_edits import bundle_copy, edit_manifest  # noqa: E402

MAJOR = int(FORMAT_VERSION.split(".")[0])


def with_version(tmp_path, version):
    b = bundle_copy(tmp_path, f"b{version}")
    edit_manifest(b, lambda m: m.update(format_version=version))
    return b


@pytest.mark.parametrize("version", [f"{MAJOR - 1}.9", f"{MAJOR - 1}.0", f"{MAJOR + 1}.0"])
def test_other_major_versions_refused(tmp_path, version):
    with pytest.raises(BundleError, match="major versions differ"):
        check_version(version)
    with pytest.raises(BundleError, match=f"bundle format version {version} is not compatible"):
        load_manifest(with_version(tmp_path, version))


def test_older_major_refused_explicitly(tmp_path):
    assert MAJOR == 1
    with pytest.raises(BundleError, match="major versions differ"):
        load_manifest(with_version(tmp_path, "0.9"))


@pytest.mark.parametrize("version", [f"{MAJOR}.0", f"{MAJOR}.9"])
def test_same_major_any_minor_loads(tmp_path, version):
    check_version(version)
    assert load_manifest(with_version(tmp_path, version)).format_version == version


def test_every_shipped_format_still_loads_and_predicts():
    """The bundles kept in runtime/tests/fixtures (1.0: dense inputs, transformer estimator;
    1.3: the previous default) and the shipped one load with their version's defaults and
    predict finite trajectories of the manifest's K."""
    from c2ftp_runtime import DEFAULT_BUNDLE, Predictor, load_manifest
    from c2ftp_runtime.synthetic import scene_inputs
    base = Path(__file__).resolve().parent / "fixtures"
    bundles = sorted(base.glob("c2ftp-edge-1.*")) + [DEFAULT_BUNDLE]
    assert len(bundles) >= 5, f"{base}: the fixture bundles 1.0, 1.3, 1.4 and 1.5 are missing"
    seen = set()
    for b in bundles:
        m = load_manifest(b)
        seen.add(m.format_version)
        out = Predictor(b, steps=3).predict(*scene_inputs(2, seed=1))
        assert out.trajectories.shape == (2, m.diffusion.k, 25, 2) and np.all(np.isfinite(out.trajectories))
        if m.format_version < "1.3":
            assert m.noise == "independent"  # the default of bundles that predate sampling.noise
    assert {"1.0", "1.3"} <= seen
