"""A thin onnxruntime session wrapper that checks names, shapes and dtypes of inputs."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort

from .errors import BundleError, InputError

_ORT_DTYPES = {"tensor(float)": np.float32, "tensor(bool)": np.bool_, "tensor(int64)": np.int64}


def session_options(threads: int | None, spinning: bool = True, dims: dict | None = None) -> ort.SessionOptions:
    """``threads``: onnxruntime's intra-op threads (None: its default); ``spinning`` False sets
    ``session.intra_op.allow_spinning`` = 0 (idle pool threads sleep instead of spinning);
    ``dims``: {axis name: size} fixed for this session (free dimension overrides)."""
    so = ort.SessionOptions()
    for name, size in (dims or {}).items():
        so.add_free_dimension_override_by_name(name, int(size))
    if threads is not None:
        if not (isinstance(threads, int) and threads >= 1):
            raise InputError(f"threads={threads!r}; expected a positive integer or None")
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
    if not spinning:
        so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    return so


DEFAULT_PROVIDERS = ("CPUExecutionProvider",)


def check_providers(providers) -> list[str]:
    """Execution-provider names, refused unless this onnxruntime build has them."""
    if providers is None:
        return list(DEFAULT_PROVIDERS)
    if isinstance(providers, str) or not all(isinstance(p, str) for p in providers) or not providers:
        raise InputError(f"providers={providers!r}; expected a non-empty list of names such as "
                         f"{list(DEFAULT_PROVIDERS)}")
    have = ort.get_available_providers()
    unknown = [p for p in providers if p not in have]
    if unknown:
        raise InputError(f"execution providers {unknown} are not in this onnxruntime build; "
                         f"available: {have}")
    return list(providers)


class Session:
    """One graph. ``spec`` is the manifest's {"inputs": [...], "outputs": [...]} with
    name / shape (ints or axis names for dynamic axes) / dtype for each tensor."""

    def __init__(self, path: Path, spec: dict, threads: int | None = None, providers=None,
                 spinning: bool = True, dims: dict | None = None):
        self.path = Path(path)
        providers = check_providers(providers)
        options = session_options(threads, spinning, dims)
        try:
            self.sess = ort.InferenceSession(str(path), sess_options=options, providers=providers)
        except Exception as e:  # onnxruntime raises its own exception types
            raise BundleError(f"{path}: onnxruntime cannot load the graph: {e}") from e
        self.inputs = spec["inputs"]
        self.outputs = [o["name"] for o in spec["outputs"]]
        have = [i.name for i in self.sess.get_inputs()]
        want = [i["name"] for i in self.inputs]
        if have != want:
            raise BundleError(f"{path}: graph inputs {have} differ from the manifest's {want}")
        for meta, i in zip(self.sess.get_inputs(), self.inputs):
            if _ORT_DTYPES.get(meta.type) != np.dtype(i["dtype"]).type:
                raise BundleError(f"{path}: input {i['name']} is {meta.type} in the graph, "
                                  f"{i['dtype']} in the manifest")

    def check(self, feeds: dict) -> dict:
        """Validate feeds against the manifest; returns the dict of dynamic axis sizes."""
        axes: dict[str, int] = {}
        for i in self.inputs:
            name = i["name"]
            if name not in feeds:
                raise InputError(f"missing input {name!r}; expected {[x['name'] for x in self.inputs]}")
            a = feeds[name]
            if not isinstance(a, np.ndarray):
                raise InputError(f"{name}: expected a numpy array, got {type(a).__name__}")
            if a.dtype != np.dtype(i["dtype"]):
                raise InputError(f"{name}: dtype {a.dtype}; expected {i['dtype']}")
            shape = i["shape"]
            if a.ndim != len(shape):
                raise InputError(f"{name}: shape {list(a.shape)}; expected {shape}")
            for n, want in zip(a.shape, shape):
                if isinstance(want, str):
                    if axes.setdefault(want, n) != n:
                        raise InputError(f"{name}: axis {want} is {n} but {axes[want]} elsewhere")
                elif n != want:
                    raise InputError(f"{name}: shape {list(a.shape)}; expected {shape}")
        return axes

    def bind(self, inputs: dict, outputs: dict):
        """An IOBinding over caller-owned C-contiguous arrays: the graph reads ``inputs`` and
        writes ``outputs`` in place at every ``run_binding`` (no per-call allocation or copy
        on the CPU provider). The arrays must outlive the binding."""
        io = self.sess.io_binding()
        for name, a in inputs.items():  # by pointer: later in-place updates are what the graph reads
            if not a.flags.c_contiguous:
                raise InputError(f"input {name}: expected a C-contiguous array to bind")
            io.bind_input(name, "cpu", 0, a.dtype, list(a.shape), a.ctypes.data)
        for name, a in outputs.items():
            if not (a.flags.c_contiguous and a.flags.writeable):
                raise InputError(f"output {name}: expected a writeable C-contiguous array")
            io.bind_output(name, "cpu", 0, a.dtype, list(a.shape), a.ctypes.data)
        return io

    def run_binding(self, io) -> None:
        self.sess.run_with_iobinding(io)

    def run(self, feeds: dict, check: bool = True) -> list[np.ndarray]:
        if check:
            self.check(feeds)
        return self.sess.run(self.outputs, feeds)
