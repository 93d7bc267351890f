"""ONNX export of the learned estimators and an ONNX Runtime backend behind the same
``predict(force, operator)`` interface (physical units in and out; normalisation inside)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import XhapError
from ..io import atomic_path, write_json

OPSET = 17


def export_onnx(name: str, out: str | Path, weights: str | Path | None = None,
                world: str | None = None) -> Path:
    """Write ``out`` (.onnx) and ``out``.json (manifest) for learned model ``name``."""
    import torch

    from ..estimators import get, names

    spec = get(name)
    if "onnx" not in spec.backends:
        onnx_models = [n for n in names() if "onnx" in get(n).backends]
        raise XhapError(f"only {', '.join(onnx_models)} export to ONNX, not {name!r}")
    est = spec.load(weights, world)
    module, L = est.module.eval(), est.window
    out = Path(out)
    f = torch.zeros(1, L, 3)
    o = torch.zeros(1, L, 6)
    import warnings

    with atomic_path(out, suffix=".onnx") as tmp, torch.no_grad(), warnings.catch_warnings():
        # the tracer warns about sqrt(d_h) (a constant) and GRU batch sizes (h0 is zero here)
        warnings.simplefilter("ignore")
        # the Transformer's fused inference kernel has no ONNX form: trace the plain ops
        fast = torch.backends.mha.get_fastpath_enabled()
        torch.backends.mha.set_fastpath_enabled(False)
        try:
            torch.onnx.export(module, (f, o), str(tmp), input_names=["force", "operator"],
                              output_names=["estimate"], opset_version=OPSET, dynamo=False,
                              dynamic_axes={"force": {0: "batch"}, "operator": {0: "batch"},
                                            "estimate": {0: "batch"}})
        except Exception as exc:  # the exporter raises many types; report one line
            raise XhapError(f"ONNX export of {name} failed: {exc}".splitlines()[0]) from None
        finally:
            torch.backends.mha.set_fastpath_enabled(fast)
    write_json(out.with_suffix(".json"), {"model": name, "window": L, "opset": OPSET,
                                          "params": est.num_params(),
                                          "source": est.manifest.get("dataset", "")})
    return out


class OnnxEstimator:
    """``predict(force [B, L, 3], operator [B, L, 6]) -> [B, 3]`` through ONNX Runtime, one
    thread by default (a 1 kHz loop owns one core)."""

    def __init__(self, path: str | Path, threads: int = 1):
        try:
            import onnxruntime as ort
        except ImportError:
            raise XhapError("the ONNX backend needs onnxruntime (pip install 'xhap[onnx]')"
                            ) from None
        path = Path(path)
        man_path = path.with_suffix(".json")
        if not path.exists():
            raise XhapError(f"{path}: ONNX file not found")
        try:
            man = json.loads(man_path.read_text()) if man_path.exists() else {}
        except json.JSONDecodeError as exc:
            raise XhapError(f"{man_path}: corrupt manifest: {exc}") from None
        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self.session = ort.InferenceSession(str(path), so,
                                                providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise XhapError(f"{path}: not a loadable ONNX model: {exc}") from None
        shape = self.session.get_inputs()[0].shape
        self.window = int(man.get("window") or shape[1])
        self.name = f"{man.get('model', path.stem)}"
        self.manifest = man
        self._params = man.get("params")
        if not isinstance(self._params, int):
            # no manifest: the weights are the graph's initializers (the normaliser included)
            import onnx

            self._params = sum(int(np.prod(t.dims)) for t in onnx.load(str(path)).graph.initializer)

    def predict(self, force, operator) -> np.ndarray:
        return self.session.run(None, {"force": np.ascontiguousarray(force, np.float32),
                                       "operator": np.ascontiguousarray(operator, np.float32)
                                       })[0]

    def num_params(self) -> int:
        return int(self._params)
