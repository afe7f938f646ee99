"""c2ftp_runtime: torch-free C2F-TP inference (numpy + onnxruntime)."""
from .backends import backend
from .errors import BundleError, C2FTPError, InputError
from .featurize import DEFAULT_SPEC, FeatureSpec, featurize_scene
from .manifest import FORMAT_VERSION, load_manifest
from .predictor import Prediction, Predictor, TrackPrediction
from .scheduler import Scheduler

__all__ = ["backend", "BundleError", "C2FTPError", "InputError", "DEFAULT_SPEC", "FeatureSpec",
           "featurize_scene", "FORMAT_VERSION", "load_manifest", "Prediction", "Predictor",
           "TrackPrediction", "Scheduler"]
__version__ = "0.1.0"
