"""MODEL_CARD.md (export/model_card.py) from hand-written manifests: each manifest field the
card reads changes the sentence it should, and the metric tables print what was measured."""
from __future__ import annotations

from c2ftp_export.model_card import model_card


def manifest(**over):
    m = {"format_version": "1.6", "created_utc": "2026-12-17T00:00:00Z", "opset": 17,
         "preset": {"name": "edge", "parameters": {"coarse": 12345, "denoiser": 67890}, "model": {}},
         "provenance": {"data": [{"dir": "data/metric"}]}}
    m.update(over)
    return m


def test_card_header_parameters_and_defaults():
    card = model_card(manifest())
    assert card.startswith("# C2F-TP Edge model card: preset `edge`")
    assert "Bundle format 1.6, created 2026-12-17T00:00:00Z, ONNX opset 17." in card
    assert "Parameters: coarse 12,345, denoiser 67,890." in card
    assert "on highway roads" in card and "K samples of the most probable mode are refined" in card
    assert "No metrics were recorded for this bundle." in card
    assert "MONA" not in card and "stage 3" not in card and "Latin hypercube" not in card
    assert "steps (3, 10, 15 tabulated, 10 by default). Outputs are metres" in card  # no refinement clause
    assert "## After the loop" not in card  # a bundle without 1.7's settings
    assert "[{'dir': 'data/metric'}]" in card and "Denoiser:" not in card
    # a denoiser trained on other data (e.g. another --repeat) is listed on its own
    same = model_card(manifest(provenance={"data": [{"dir": "d"}], "denoiser_data": [{"dir": "d"}]}))
    assert "Denoiser:" not in same
    other = model_card(manifest(provenance={"data": [{"dir": "d"}], "denoiser_data": [{"dir": "d", "repeat": 4}]}))
    assert "Denoiser:\n\n```\n[{'dir': 'd', 'repeat': 4}]\n```" in other


def test_card_sampling_refinement_and_roads():
    card = model_card(manifest(sampling={"placement": "by_probability", "noise": "latin_hypercube"},
                               diffusion={"refined": True, "eps_basis": 8},
                               domain={"roads": "highway and urban"}))
    assert ("K samples spread over the modes by their probabilities (their noise stratified within each mode, "
            "a Latin hypercube) are refined") in card
    assert ("steps (3, 10, 15 tabulated, 10 by default), fine-tuned through the reverse loop from the coarse samples it starts "
            "from (stage 3); each step's correction restricted to 8 smooth dct components per axis.") in card
    assert "on highway and urban roads" in card and "plus 8 minutes of MONA urban traffic" in card
    poly = manifest(diffusion={"eps_basis": 6}, preset=dict(manifest()["preset"], model={"eps_basis_kind": "poly"}))
    assert "by default), each step's correction restricted to 6 smooth poly components per axis." in model_card(poly)
    assert "K samples of the most probable mode are refined" in model_card(manifest(sampling={"noise": "independent"}))


def test_card_metric_tables_per_source():
    rep = {"n_samples": 198, "steps": 10, "k": 20,
           "models": {"c2ftp": {"minADE": [0.1, 0.2, 0.3, 0.4, 0.666], "minFDE": [1.0, 2.0, 3.0, 4.0, 5.0]}}}
    card = model_card(manifest(metrics={"commonroad": rep}))
    assert "### commonroad (n = 198, tau = 10, K = 20)" in card
    assert "| c2ftp | minADE | 0.10 | 0.20 | 0.30 | 0.40 | 0.67 |" in card
    assert "| c2ftp | minFDE | 1.00 | 2.00 | 3.00 | 4.00 | 5.00 |" in card
    assert "No metrics were recorded" not in card


def test_card_says_what_happens_after_the_loop_in_words():
    w = [0.0] * 10 + [(i + 1) / 15 for i in range(15)]
    card = model_card(manifest(format_version="1.7", diffusion={"refine_blend": w, "default_steps": 5,
                                                                "schedules": {"3": {}, "5": {}, "10": {}}},
                               sampling={"turns": {"min_yaw_rate_rad_s": 0.08, "share": 0.2}},
                               provenance={"data": [], "calibration": {"val": ["ngsim", "mona"], "steps": 5,
                                                                       "seeds": [0, 1, 2]}}))
    assert "steps (3, 5, 10 tabulated, 5 by default)" in card
    assert "0 for steps 1-10 (2 s: the coarse samples), 1 at step 25." in card
    assert "yaw rate now reaches 0.08 rad/s, 20% of its samples are constant-turn-rate rollouts" in card
    assert "validation splits of ngsim, mona at tau = 5 (sampling seeds [0, 1, 2])" in card


def test_card_shows_a_step_study_by_horizon_as_ratios_to_the_coarse_samples():
    rows = [{"tau": 0, "minADE": [0.1, 0.2, 0.4, 0.5, 1.0], "minFDE": [0.2, 0.4, 0.8, 1.0, 2.0]},
            {"tau": 5, "minADE": [0.1, 0.19, 0.38, 0.5, 0.9], "minFDE": [0.22, 0.4, 0.76, 1.0, 1.5]}]
    rep = {"n_samples": 10, "steps": 5, "k": 20, "models": {}, "step_study": {"seeds": [0, 1], "rows": rows}}
    card = model_card(manifest(metrics={"mona": rep}))
    assert "Step study (sampling seeds [0, 1]): the output at each tau" in card
    assert "| 5 | 1.000 / 0.950 / 0.950 / 1.000 / 0.900 | 1.100 / 1.000 / 0.950 / 1.000 / 0.750 |" in card
    assert "| 0 |" not in card  # the coarse samples are the denominator, not a row
    assert "Step study" not in model_card(manifest(metrics={"mona": {**rep, "step_study": None}}))


def test_attach_metrics_rewrites_the_manifest_and_card_and_keeps_the_graphs(tmp_path):
    import shutil

    import pytest

    from c2ftp_export.rewrite import attach_metrics
    from c2ftp_runtime import DEFAULT_BUNDLE, InputError, load_manifest
    b = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, b)
    before = load_manifest(b)
    rows = [{"tau": 0, "minADE": [1.0] * 5, "minFDE": [2.0] * 5}, {"tau": 3, "minADE": [0.9] * 5, "minFDE": [2.2] * 5}]
    got = attach_metrics(b, {"mona": {"step_study": {"seeds": [0], "rows": rows}}})
    assert got.metrics["mona"]["step_study"]["rows"] == rows
    assert got.metrics["mona"]["models"] == before.metrics["mona"]["models"]  # merged, not replaced
    assert got.metrics["commonroad"] == before.metrics["commonroad"]
    assert {k: g["sha256"] for k, g in got.graphs.items()} == {k: g["sha256"] for k, g in before.graphs.items()}
    card = (b / "MODEL_CARD.md").read_text()
    assert "| 3 | 0.900 / 0.900 / 0.900 / 0.900 / 0.900 | 1.100 / 1.100 / 1.100 / 1.100 / 1.100 |" in card
    with pytest.raises(InputError, match=r"no metrics for splits \['highD'\]; expected some of \['commonroad', 'mona'"):
        attach_metrics(b, {"highD": {"step_study": {}}})
    assert load_manifest(b).metrics["mona"]["step_study"]["rows"] == rows  # the refused call left it as it was
