"""The manifest's stored step schedules (c2ftp_runtime/manifest.py check_schedules): each
tabulated tau must lie in 1 .. num_steps and equal, field by field and within 1e-6, the
table its betas and eta give; a wrong value, a wrong length or a bad tau is refused naming
it. Manifests edited in memory from the shipped one. Torch-free."""
from __future__ import annotations

import copy
import json
import re

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE
from c2ftp_runtime.errors import BundleError
from c2ftp_runtime.manifest import Manifest
from c2ftp_runtime.scheduler import Scheduler

SHIPPED = json.loads((DEFAULT_BUNDLE / "manifest.json").read_text())


def with_schedule(tau, table=None, fn=None):
    m = copy.deepcopy(SHIPPED)
    d = m["diffusion"]
    if table is None:
        table = {k: list(map(float, v)) for k, v in Scheduler(np.asarray(d["betas"]), eta=d["eta"]).table(tau).items()}
    d["schedules"][str(tau)] = table
    if fn:
        fn(d["schedules"][str(tau)])
    return m


def load(m):
    return Manifest.from_json(m, "test-manifest")


def test_schedules_of_one_step_and_of_every_step_load():
    n = SHIPPED["diffusion"]["num_steps"]
    assert 1 in load(with_schedule(1)).diffusion.schedules
    assert n in load(with_schedule(n)).diffusion.schedules


def test_a_tau_outside_one_to_num_steps_is_refused_naming_it():
    n = SHIPPED["diffusion"]["num_steps"]
    good = with_schedule(3)["diffusion"]["schedules"]["3"]
    for tau in (0, n + 1):
        m = copy.deepcopy(SHIPPED)
        m["diffusion"]["schedules"][str(tau)] = good
        with pytest.raises(BundleError, match=rf"test-manifest: schedule tau={tau}; expected 1\.\.{n}"):
            load(m)


@pytest.mark.parametrize("key", ["a", "b", "beta", "c", "t"])
def test_a_coefficient_off_by_more_than_the_tolerance_is_refused_naming_the_field(key):
    def nudge(tab):
        tab[key][1] = tab[key][1] * (1 + 1e-5) + 1e-5
    with pytest.raises(BundleError, match=rf"schedule tau=5 field '{key}' = .* differs from the one its betas give"):
        load(with_schedule(5, fn=nudge))


def test_a_coefficient_within_the_tolerance_loads():
    def nudge(tab):
        tab["a"][1] *= 1 + 1e-7
    load(with_schedule(5, fn=nudge))


@pytest.mark.parametrize("cut", [1, 4])
def test_a_schedule_of_the_wrong_length_is_refused(cut):
    """One step short (lengths 4 vs 5) or a single step left (broadcastable against 5)."""
    def shorten(tab):
        for k in tab:
            tab[k] = tab[k][:cut] if cut == 1 else tab[k][:-1]
    with pytest.raises(BundleError, match="schedule tau=5 field 't'"):
        load(with_schedule(5, fn=shorten))


def test_bad_betas_are_refused_as_the_betas():
    m = copy.deepcopy(SHIPPED)
    m["diffusion"]["betas"][3] = 1.5
    with pytest.raises(BundleError, match="test-manifest: diffusion.betas"):
        load(m)


def test_fields_an_old_format_predates_take_their_documented_defaults():
    """A manifest without the optional diffusion, sampling, encoding and domain fields (what
    format 1.0 wrote) reads with k 20, default tau 10 (tabulated here), a linear schedule, no
    basis, not refined, top-mode placement with independent noise, dense neighbours, highway."""
    m = copy.deepcopy(SHIPPED)
    for k in ("k", "default_steps", "schedule", "beta_start", "beta_end", "eps_basis", "refined", "update"):
        m["diffusion"].pop(k, None)
    for k in ("sampling", "neighbour_encoding", "domain", "estimator_kind", "social_pooling", "metrics", "opset",
              "grid", "modes", "created_utc", "provenance"):
        m.pop(k, None)
    man = load(m)
    assert (man.placement_rule, man.noise_rule, man.neighbour_rule, man.created_utc) == ("", "", "", "")
    assert (man.grid, man.modes, man.provenance) == ({}, {}, {})
    d = man.diffusion
    assert (d.k, d.default_steps, d.schedule, d.beta_start, d.beta_end, d.eps_basis, d.refined) == \
        (20, 10, "linear", None, None, 0, False)
    assert d.update.startswith("y <- a*y - b*eps + c*z")
    assert (man.placement, man.noise, man.neighbour_encoding, man.roads) == ("top_mode", "independent", "dense", "highway")
    assert (man.estimator_kind, man.social_pooling, man.metrics, man.opset) == ("transformer", "dense", {}, None)


def test_stored_fields_are_read_as_given():
    m = copy.deepcopy(SHIPPED)
    m["diffusion"].update(k=7, schedule="a name of its own", beta_start=0.0001, beta_end=0.05, update="custom text",
                          default_steps=15)
    d = load(m).diffusion
    assert (d.k, d.beta_start, d.beta_end, d.update) == (7, 0.0001, 0.05, "custom text")
    assert d.default_steps == 15 != SHIPPED["diffusion"]["default_steps"] and d.eps_basis == SHIPPED["diffusion"]["eps_basis"]
    assert d.refined is True and d.schedule == "a name of its own"


def test_a_diffusion_entry_without_eta_is_refused_naming_what_it_needs():
    m = copy.deepcopy(SHIPPED)
    del m["diffusion"]["eta"]
    with pytest.raises(BundleError, match=r"^test-manifest: diffusion: KeyError 'eta'; expected betas, eta and "
                                          r"schedules of \['t', 'beta', 'a', 'b', 'c'\]$"):
        load(m)


def test_a_neighbour_encoding_without_kind_or_rule_reads_dense_and_no_rule():
    m = copy.deepcopy(SHIPPED)
    m["neighbour_encoding"] = {}
    man = load(m)
    assert (man.neighbour_encoding, man.neighbour_rule) == ("dense", "")


def test_not_an_object_is_refused_naming_its_type():
    with pytest.raises(BundleError, match="test-manifest: expected a JSON object, got list"):
        load([1, 2])


def test_the_tolerance_is_relative_1e6():
    """a off by 3e-6 of itself: inside numpy's default rtol (1e-5), outside the manifest's 1e-6;
    the message shows the first four values of each."""
    def nudge(tab):
        tab["a"][2] *= 1 + 3e-6
    with pytest.raises(BundleError, match=r"field 'a' = \[[^\],]+(, [^\],]+){3}\]\.\.\. differs from the one its "
                                          r"betas give \(\[[^\],]+(, [^\],]+){3}\]\.\.\.\)"):
        load(with_schedule(5, fn=nudge))


def test_every_descriptive_field_is_read_as_stored():
    """The shipped manifest's descriptive fields (units, rules, grid, modes, opset, time,
    provenance, metrics) come back as written; an error names the manifest file it is in."""
    from c2ftp_runtime.manifest import load_manifest
    man = load_manifest(DEFAULT_BUNDLE)
    s = SHIPPED
    assert man.units == s["units"] and man.grid == s.get("grid", {}) and man.modes == s.get("modes", {})
    assert man.opset == s.get("opset") and man.created_utc == s.get("created_utc", "")
    assert man.provenance == s.get("provenance", {}) and man.metrics == s.get("metrics", {})
    assert man.neighbour_rule == s["neighbour_encoding"].get("rule", "") and man.placement_rule == s["sampling"].get("rule", "")
    assert man.noise_rule == s["sampling"].get("noise_rule", "")
    assert all(isinstance(x, str) and x for x in (man.neighbour_rule, man.placement_rule, man.noise_rule))
    with pytest.raises(BundleError, match=r"^manifest\.json of a test: expected a JSON object"):
        Manifest.from_json([], "manifest.json of a test")


def test_a_bad_feature_spec_is_refused_as_the_feature_spec():
    m = copy.deepcopy(SHIPPED)
    m["feature_spec"]["bogus_key"] = 1
    with pytest.raises(BundleError, match=r"^test-manifest: feature_spec: unknown feature-spec keys \['bogus_key'\]"):
        load(m)


def test_a_coefficient_that_is_zero_must_be_zero_to_1e_12():
    """eta 0: every step's noise coefficient c is 0, and 1e-10 is refused (the absolute
    tolerance is 1e-12, numpy's default 1e-8 would let it through); 1e-13 loads."""
    assert SHIPPED["diffusion"]["eta"] == 0

    def nudge(v):
        return lambda tab: tab["c"].__setitem__(1, v)
    with pytest.raises(BundleError, match="schedule tau=5 field 'c'"):
        load(with_schedule(5, fn=nudge(1e-10)))
    load(with_schedule(5, fn=nudge(1e-13)))


def write_manifest(tmp_path, m):
    (tmp_path / "manifest.json").write_text(json.dumps(m))
    return tmp_path / "manifest.json"


def test_load_manifest_names_the_manifest_file_in_its_errors(tmp_path):
    from c2ftp_runtime.manifest import load_manifest
    m = copy.deepcopy(SHIPPED)
    del m["units"]
    path = write_manifest(tmp_path, m)
    with pytest.raises(BundleError, match=rf"^{re.escape(str(path))}: missing keys \['units'\]"):
        load_manifest(tmp_path)


def test_load_manifest_names_the_role_of_a_graph_file_outside_the_bundle(tmp_path):
    from c2ftp_runtime.manifest import load_manifest
    m = copy.deepcopy(SHIPPED)
    m["graphs"]["context"]["file"] = "../context.onnx"
    write_manifest(tmp_path, m)
    (tmp_path / "coarse.onnx").write_bytes((DEFAULT_BUNDLE / m["graphs"]["coarse"]["file"]).read_bytes())
    with pytest.raises(BundleError, match=r"^graph 'context': file '\.\./context\.onnx' leaves the bundle"):
        load_manifest(tmp_path, verify_hashes=False)


def _set(path, value):
    def edit(m):
        *keys, last = path
        for k in keys:
            m = m[k]
        if value is None:
            del m[last]
        else:
            m[last] = value
    return edit


@pytest.mark.parametrize("edit, message", [
    (_set(["sampling", "placement"], "everywhere"),
     "sampling.placement='everywhere'; expected one of ['top_mode', 'by_probability']"),
    (_set(["sampling", "noise"], "pink"), "sampling.noise='pink'; expected one of ['independent', 'latin_hypercube']"),
    (_set(["neighbour_encoding", "kind"], "sparse"),
     "neighbour_encoding 'sparse'; this runtime reads 'dense' (format 1.0) or 'slots' (1.1)"),
    (_set(["scale"], [1.0]), "scale [1.0]; expected two positive metres per unit"),
    (_set(["scale"], [1.0, 0.0]), "scale [1.0, 0.0]; expected two positive metres per unit"),
    (_set(["scale"], [float("nan"), 1.0]), "scale [nan, 1.0]; expected two positive metres per unit"),
    (_set(["diffusion", "default_steps"], 101), "diffusion default_steps 101 / k 20; expected 1..100 and >= 1"),
    (_set(["diffusion", "k"], 0), "diffusion default_steps 5 / k 0; expected 1..100 and >= 1"),
    (_set(["graphs", "estimator"], None), "no graph entry 'estimator'; expected ['coarse', 'context', 'estimator']"),
])
def test_a_bad_descriptive_entry_is_refused_naming_the_manifest_the_value_and_the_allowed(edit, message):
    assert (SHIPPED["diffusion"]["num_steps"], SHIPPED["diffusion"]["k"], SHIPPED["diffusion"]["default_steps"]) == (100, 20, 5)
    m = copy.deepcopy(SHIPPED)
    edit(m)
    with pytest.raises(BundleError, match="^" + re.escape(f"test-manifest: {message}") + "$"):
        load(m)


@pytest.mark.parametrize("steps", [1, 100])
def test_a_default_tau_at_either_end_of_one_to_num_steps_loads(steps):
    m = with_schedule(steps)
    m["diffusion"]["default_steps"] = steps
    assert SHIPPED["diffusion"]["num_steps"] == 100 and load(m).diffusion.default_steps == steps


def test_a_default_of_one_sample_loads():
    m = copy.deepcopy(SHIPPED)
    m["diffusion"]["k"] = 1
    assert load(m).diffusion.k == 1
