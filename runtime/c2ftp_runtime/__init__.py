"""c2ftp_runtime: torch-free C2F-TP inference (numpy + onnxruntime).

The default bundle ships inside the package (``default_bundle()``); nothing is fetched."""
from pathlib import Path as _Path

from .backends import backend, backend_info
from .errors import BundleError, C2FTPError, InputError
from .featurize import DEFAULT_SPEC, FeatureSpec, featurize_scene
from .lane_paths import LanePathMix
from .manifest import FORMAT_VERSION, load_manifest
from .predictor import Prediction, Predictor, TrackPrediction
from .resample import ResampleRule, resample_tracks
from .scene import ScenePrediction, ScenePredictor
from .scheduler import Scheduler
from .sideways import SidewaysMix

# the shipped edge bundle (format in its manifest.json); c2ftp-runtime's wheel carries it
DEFAULT_BUNDLE = _Path(__file__).resolve().parent / "bundles" / "c2ftp-edge"


def default_bundle() -> _Path:
    """The bundle that ships with this package (BundleError when an install lacks it)."""
    if not (DEFAULT_BUNDLE / "manifest.json").is_file():
        raise BundleError(f"{DEFAULT_BUNDLE}: the default bundle is missing from this install; "
                          "pass a bundle directory")
    return DEFAULT_BUNDLE


__all__ = ["DEFAULT_BUNDLE", "default_bundle", "backend", "backend_info", "BundleError", "C2FTPError", "InputError", "DEFAULT_SPEC", "FeatureSpec",
           "featurize_scene", "FORMAT_VERSION", "load_manifest", "Prediction", "Predictor",
           "TrackPrediction", "Scheduler", "ResampleRule", "resample_tracks", "ScenePredictor",
           "ScenePrediction", "LanePathMix", "SidewaysMix"]
__version__ = "0.2.0"
