"""Versioned model directories, and the learned dynamics source for the SMC.

Layout of a model directory (format version 1)::

    model.json   {"format": "tiltctl-model", "format_version": 1, "kind": "pdp" | "direct", "arch",
                  "stateful", "inputs": {net: [state indices]}, "params": {net: count},
                  "weights": {net: {"file", "sha256"}}, "metrics", "config", "dataset": {"meta",
                  "sha256"}, "torch_version", "created_utc"}
    a.pt, G.pt   (kind "pdp")     state_dicts, including the float64 scaling buffers
    direct.pt    (kind "direct")  state_dict of the direct controller

Writes are atomic at the directory level: everything is written into a fresh temporary sibling
directory, then renamed into place (an existing directory is first renamed aside and removed after
the swap).  An interrupted save leaves either the old directory or the new one, never a mixture; a
leftover ``.<name>.tmp-*`` sibling may remain and is safe to delete.  model.json records the sha256 of
every weight file, so a damaged or swapped weight file is detected on load.

Every problem on load raises ``ModelDirError`` (a ValueError) naming the file and what to do.
"""
from __future__ import annotations

import datetime
import hashlib
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch

from .nets import A_INPUTS, G_INPUTS, ARCHS, count_params, make_pdp

FORMAT = "tiltctl-model"
FORMAT_VERSION = 1
KINDS = ("pdp", "direct")
MODEL_JSON = "model.json"
PDP_FILES = {"a": "a.pt", "G": "G.pt"}
DIRECT_FILE = "direct.pt"


class ModelDirError(ValueError):
    """A model directory is missing, incomplete, corrupt, of another format version or kind."""


# ----------------------------------------------------------------------------- writing

def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else str(f)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    return str(obj)


def _state_bytes(net) -> bytes:
    buf = io.BytesIO()
    torch.save({k: v.detach().clone().contiguous() for k, v in net.state_dict().items()}, buf)
    return buf.getvalue()


def _write_dir(out_dir, files: dict[str, bytes], meta: dict) -> Path:
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(meta)
    meta["weights"] = {name: {"file": fname, "sha256": hashlib.sha256(data).hexdigest()}
                       for name, (fname, data) in files.items()}
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)          # mkdtemp makes it 0700; a model dir is an ordinary directory
    try:
        for fname, data in files.values():
            with open(tmp / fname, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        with open(tmp / MODEL_JSON, "w") as fh:
            json.dump(_jsonable(meta), fh, indent=1, sort_keys=False)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        old = None
        if out.exists():
            if not out.is_dir():
                raise ModelDirError(f"{out}: exists and is not a directory; choose another output path")
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.rmdir(old)
            os.replace(out, old)
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _common_meta(kind, arch, stateful, metrics, config, dataset_meta, dataset_sha256) -> dict:
    return {"format": FORMAT, "format_version": FORMAT_VERSION, "kind": kind, "arch": arch,
            "stateful": bool(stateful), "metrics": metrics or {}, "config": config or {},
            "dataset": {"meta": dataset_meta or {}, "sha256": dataset_sha256},
            "torch_version": torch.__version__,
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def save_pdp(out_dir, net_a, net_G, *, arch: str, stateful: bool = False, metrics=None, config=None,
             dataset_meta=None, dataset_sha256=None) -> Path:
    """Write a "pdp" model directory (a.pt, G.pt, model.json) atomically; returns its path."""
    if arch not in ARCHS:
        raise ValueError(f"arch: expected one of {ARCHS}, found {arch!r}")
    meta = _common_meta("pdp", arch, stateful, metrics, config, dataset_meta, dataset_sha256)
    meta["inputs"] = {"a": list(A_INPUTS), "G": list(G_INPUTS)}
    meta["outputs"] = {"a": "a (6)", "G": "G (6x8) row-major, 48"}
    meta["params"] = {"a": count_params(net_a), "G": count_params(net_G)}
    files = {"a": (PDP_FILES["a"], _state_bytes(net_a)), "G": (PDP_FILES["G"], _state_bytes(net_G))}
    return _write_dir(out_dir, files, meta)


def save_direct(out_dir, net, *, arch: str, stateful: bool = False, metrics=None, config=None,
                dataset_meta=None, dataset_sha256=None) -> Path:
    """Write a "direct" model directory (direct.pt, model.json) atomically; returns its path."""
    from .direct_nets import DIRECT_ARCHS
    if arch not in DIRECT_ARCHS:
        raise ValueError(f"arch: expected one of {DIRECT_ARCHS}, found {arch!r}")
    meta = _common_meta("direct", arch, stateful, metrics, config, dataset_meta, dataset_sha256)
    meta["inputs"] = {"direct": "[x_bar (x[0:6]), x_bar_d (xd[0:6])]"}
    meta["outputs"] = {"direct": "u = [w1..w4 rad/s, beta1..beta4 rad]"}
    meta["params"] = {"direct": count_params(net)}
    return _write_dir(out_dir, {"direct": (DIRECT_FILE, _state_bytes(net))}, meta)


# ----------------------------------------------------------------------------- reading

def read_meta(model_dir, kind: str | None = None) -> dict:
    """model.json of a model directory, checked for format, version and (optionally) kind."""
    d = Path(model_dir)
    if not d.is_dir():
        raise ModelDirError(f"{d}: model directory not found; train one (tiltctl train ...) or pass "
                            "the right --model path")
    path = d / MODEL_JSON
    if not path.is_file():
        raise ModelDirError(f"{path}: missing; the directory is not a complete tiltctl model "
                            "(interrupted save?); re-run training")
    try:
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelDirError(f"{path}: not valid JSON ({exc}); the file is corrupt, re-run training") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelDirError(f"{path}: not a tiltctl model file (format {meta.get('format')!r} if any, "
                            f"expected {FORMAT!r})" if isinstance(meta, dict) else
                            f"{path}: not a tiltctl model file (expected a JSON object)")
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise ModelDirError(f"{path}: format_version {version!r}, this tiltctl reads version "
                            f"{FORMAT_VERSION}; re-train or re-save the model with this version")
    if meta.get("kind") not in KINDS:
        raise ModelDirError(f"{path}: kind {meta.get('kind')!r}, expected one of {KINDS}")
    if kind is not None and meta["kind"] != kind:
        raise ModelDirError(f"{path}: kind {meta['kind']!r}, expected {kind!r}; pass a "
                            f"{kind} model directory here")
    return meta


def _load_state(model_dir: Path, meta: dict, name: str, net) -> None:
    entry = (meta.get("weights") or {}).get(name)
    fname = entry.get("file") if isinstance(entry, dict) else None
    if not fname:
        raise ModelDirError(f"{model_dir / MODEL_JSON}: no weight file listed for {name!r}; re-run training")
    path = model_dir / fname
    if not path.is_file():
        raise ModelDirError(f"{path}: weight file missing; the model directory is incomplete, re-run training")
    data = path.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    if entry.get("sha256") and entry["sha256"] != digest:
        raise ModelDirError(f"{path}: sha256 {digest[:12]}... does not match model.json "
                            f"({str(entry['sha256'])[:12]}...); the file is corrupt or from another "
                            "model, re-run training")
    try:
        state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
        net.load_state_dict(state, strict=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling/shape problem is a corrupt file
        raise ModelDirError(f"{path}: cannot load weights ({type(exc).__name__}: {exc}); the file is "
                            "corrupt or from another architecture, re-run training") from None
    n = count_params(net)
    want = (meta.get("params") or {}).get(name)
    if want is not None and want != n:
        raise ModelDirError(f"{path}: {n} parameters, model.json says {want}; re-run training")
    net.eval()


def load_pdp(model_dir):
    """(net_a, net_G, meta) of a "pdp" model directory (float32 parameters, float64 scaling, eval mode)."""
    d = Path(model_dir)
    meta = read_meta(d, "pdp")
    arch = meta.get("arch")
    if arch not in ARCHS:
        raise ModelDirError(f"{d / MODEL_JSON}: arch {arch!r}, expected one of {ARCHS}")
    inputs = meta.get("inputs") or {}
    if list(inputs.get("a", A_INPUTS)) != list(A_INPUTS) or list(inputs.get("G", G_INPUTS)) != list(G_INPUTS):
        raise ModelDirError(f"{d / MODEL_JSON}: input indices {inputs} differ from this tiltctl's "
                            f"{{'a': {list(A_INPUTS)}, 'G': {list(G_INPUTS)}}}; re-run training")
    nets = {}
    for which in ("a", "G"):
        nets[which] = make_pdp(arch, which)
        _load_state(d, meta, which, nets[which])
    return nets["a"], nets["G"], meta


def load_direct(model_dir):
    """(net, meta) of a "direct" model directory (eval mode)."""
    from .direct_nets import DIRECT_ARCHS, make_direct
    d = Path(model_dir)
    meta = read_meta(d, "direct")
    arch = meta.get("arch")
    if arch not in DIRECT_ARCHS:
        raise ModelDirError(f"{d / MODEL_JSON}: arch {arch!r}, expected one of {DIRECT_ARCHS}")
    net = make_direct(arch)
    _load_state(d, meta, "direct", net)
    return net, meta


# ----------------------------------------------------------------------------- dynamics source

# PDPSource.affine slices the inputs directly (faster than fancy indexing); keep it in step with nets.py
assert tuple(A_INPUTS) == (3, 4, 5, 9, 10, 11) and tuple(G_INPUTS) == (3, 4, 5), "update PDPSource.affine"


class _DenseF64:
    """Float64 evaluator of a PDP network with minimal per-call overhead (same arithmetic as the module).

    backend "torch": pre-transposed float64 weights, torch.addmm/tanh/sigmoid under no_grad;
    backend "numpy": the same weights as numpy arrays (about 2.5x less per-call overhead at B = 1).
    """

    def __init__(self, net, backend: str = "torch"):
        net = net.double().eval()
        self.backend = backend
        conv = (lambda t: t.detach().clone().contiguous()) if backend == "torch" else \
            (lambda t: t.detach().numpy().copy())
        self.x_mean, self.x_std = conv(net.x_mean), conv(net.x_std)
        self.y_mean, self.y_std = conv(net.y_mean), conv(net.y_std)
        if hasattr(net, "lstm"):
            self.kind = "lstm"
            self.w_ih_t = conv(net.lstm.weight_ih.T)
            self.w_hh_t = conv(net.lstm.weight_hh.T)
            self.b = conv(net.lstm.bias)
            self.hidden = net.lstm.hidden_size
            self.head_w_t = conv(net.head.weight.T)
            self.head_b = conv(net.head.bias)
        else:
            self.kind = "mlp"
            self.layers = [(conv(l.weight.T), conv(l.bias)) for l in net.layers]

    def __call__(self, x, state=None):
        return self._torch(x, state) if self.backend == "torch" else self._numpy(x, state)

    def _torch(self, x, state=None):
        z = (x - self.x_mean) / self.x_std
        if self.kind == "mlp":
            for w, b in self.layers[:-1]:
                z = torch.tanh(torch.addmm(b, z, w))
            w, b = self.layers[-1]
            return torch.addmm(b, z, w) * self.y_std + self.y_mean, None
        gates = torch.addmm(self.b, z, self.w_ih_t)
        if state is not None:
            gates = torch.addmm(gates, state[0], self.w_hh_t)
        n = self.hidden
        sig = torch.sigmoid(gates)
        c = sig[:, :n] * torch.tanh(gates[:, 2 * n:3 * n])
        if state is not None:
            c = torch.addcmul(c, sig[:, n:2 * n], state[1])
        h = sig[:, 3 * n:] * torch.tanh(c)
        return torch.addmm(self.head_b, h, self.head_w_t) * self.y_std + self.y_mean, (h, c)

    def _numpy(self, x, state=None):
        z = (x - self.x_mean) / self.x_std
        if self.kind == "mlp":
            for w, b in self.layers[:-1]:
                z = np.tanh(z @ w + b)
            w, b = self.layers[-1]
            return (z @ w + b) * self.y_std + self.y_mean, None
        gates = z @ self.w_ih_t + self.b
        if state is not None:
            gates = gates + state[0] @ self.w_hh_t
        n = self.hidden
        sig = 1.0 / (1.0 + np.exp(-gates))
        c = sig[:, :n] * np.tanh(gates[:, 2 * n:3 * n])
        if state is not None:
            c = sig[:, n:2 * n] * state[1] + c
        h = sig[:, 3 * n:] * np.tanh(c)
        return (h @ self.head_w_t + self.head_b) * self.y_std + self.y_mean, (h, c)


class PDPSource:
    """Learned dynamics for the SMC: ``affine(x)`` -> (a_hat (B, 6), G_hat (B, 6, 8)), float64.

    Built from a loaded pair of PDP nets (or ``PDPSource.from_dir(path)``).  The nets are copied to
    float64 and evaluated with their weights pre-transposed, without nn.Module call overhead:
    ``backend="torch"`` (default) under ``torch.no_grad()``, or ``backend="numpy"`` (the same float64
    arithmetic in numpy, lower per-call overhead).  Stateless nets: the paper's length-1, zero-state
    forward, equal to the float64 module's ``net(x)`` up to rounding (~1e-16 relative).
    ``stateful=True`` (LSTM only): (h, c) is carried from one call to the next, one state per batch
    row; ``reset()`` returns to zero state (required before changing the batch size).

    Measured per call at B = 1 (best of 5 x 1000 calls, 1 thread, on the 2-core machine at load 5-7
    from other jobs, so upper bounds): torch MLP 91-114 us, LSTM 105-144 us, stateful LSTM ~180 us;
    numpy MLP ~49 us, LSTM ~56 us, stateful LSTM ~76 us.  (nn.Module calls: ~2x the torch figure.)
    """

    def __init__(self, net_a, net_G, *, stateful: bool = False, meta: dict | None = None,
                 backend: str = "torch"):
        import copy
        if backend not in ("torch", "numpy"):
            raise ValueError(f"backend: expected 'torch' or 'numpy', found {backend!r}")
        self.meta = meta or {}
        self.stateful = bool(stateful)
        self.backend = backend
        if self.stateful and not (hasattr(net_a, "lstm") and hasattr(net_G, "lstm")):
            raise ValueError("stateful=True needs LSTM PDP networks")
        self._a = _DenseF64(copy.deepcopy(net_a), backend)
        self._g = _DenseF64(copy.deepcopy(net_G), backend)
        self._state = None

    @classmethod
    def from_dir(cls, model_dir, *, stateful: bool | None = None, backend: str = "torch") -> "PDPSource":
        net_a, net_G, meta = load_pdp(model_dir)
        return cls(net_a, net_G, stateful=meta.get("stateful", False) if stateful is None else stateful,
                   meta=meta, backend=backend)

    def reset(self) -> None:
        self._state = None

    def affine(self, x: np.ndarray):
        x = np.asarray(x, dtype=np.float64)
        single = x.ndim == 1
        if single:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != 12:
            raise ValueError(f"x: expected shape (12,) or (B, 12), found {np.shape(x)}")
        xa = np.concatenate([x[:, 3:6], x[:, 9:12]], axis=1)        # A_INPUTS
        xg = np.ascontiguousarray(x[:, 3:6])                         # G_INPUTS
        sa = sg = None
        if self.stateful and self._state is not None:
            sa, sg = self._state
            if sa[0].shape[0] != x.shape[0]:
                raise ValueError(f"x: batch size {x.shape[0]} differs from the carried state's "
                                 f"{sa[0].shape[0]}; call reset() first")
        if self.backend == "torch":
            with torch.no_grad():
                a, sa = self._a._torch(torch.from_numpy(xa), sa)
                g, sg = self._g._torch(torch.from_numpy(xg), sg)
            a, g = a.numpy(), g.numpy()
        else:
            a, sa = self._a._numpy(xa, sa)
            g, sg = self._g._numpy(xg, sg)
        if self.stateful:
            self._state = (sa, sg)
        g = g.reshape(-1, 6, 8)
        return (a[0], g[0]) if single else (a, g)


__all__ = ["ModelDirError", "FORMAT_VERSION", "save_pdp", "load_pdp", "save_direct", "load_direct",
           "read_meta", "PDPSource"]
