"""Versioned model directories: the one format trained models are saved in and loaded from.

Layout of a model directory (format version 1)::

    model.json   {"format": "tiltctl-model", "format_version": 1, "kind": "pdp" | "direct", "arch",
                  "stateful", "inputs": {net: [state indices]}, "params": {net: count},
                  "weights": {net: {"file", "sha256"}}, "metrics", "config", "dataset": {"meta",
                  "sha256"}, "torch_version", "created_utc"; kind "pdp" also "envelope": each net's
                  input range over its training split, tiltctl.learning.envelope)}
    a.pt, G.pt   (kind "pdp")     state_dicts, including the float64 scaling buffers
    direct.pt    (kind "direct")  state_dict of the direct controller

Writes are atomic at the directory level: everything is written into a fresh temporary sibling
directory, then renamed into place (an existing directory is first renamed aside and removed after
the swap).  An interrupted save leaves either the old directory or the new one, never a mixture; a
leftover ``.<name>.tmp-*`` sibling may remain and is safe to delete.  model.json records the sha256 of
every weight file, so a damaged or swapped weight file is detected on load.

A "pdp" directory saved without an envelope (trained before envelopes were recorded, or saved from
nets without training data) loads with ``meta["envelope"]`` absent: the export then compiles no
envelope check and its manifest says why (``tiltctl export``); a malformed envelope is refused.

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

from tiltctl.learning import envelope as envelope_mod
from tiltctl.learning import residual as residual_mod
from tiltctl.learning.nets import A_INPUTS, G_INPUTS, ARCHS, INPUT_MODES, count_params, input_map, make_pdp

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
            # the vehicle the training data flew: its record, or "unknown" (flight logs of a real vehicle)
            "vehicle": (dataset_meta or {}).get("vehicle", "unknown"),
            "torch_version": torch.__version__,
            "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def save_pdp(out_dir, net_a, net_G, *, arch: str, stateful: bool = False, metrics=None, config=None,
             dataset_meta=None, dataset_sha256=None, envelope: dict | None = None, base=None) -> Path:
    """Write a "pdp" model directory (a.pt, G.pt, model.json) atomically; returns its path.
    ``envelope``: the training inputs' range (tiltctl.learning.envelope.record), or None (no check).
    ``base``: the VehicleParams whose model the nets correct (a residual PDP), or None."""
    if arch not in ARCHS:
        raise ValueError(f"arch: expected one of {ARCHS}, found {arch!r}")
    meta = _common_meta("pdp", arch, stateful, metrics, config, dataset_meta, dataset_sha256)
    meta["inputs"] = {"a": list(A_INPUTS), "G": list(G_INPUTS)}
    mode = getattr(net_G, "input_mode", "paper")
    meta["input_mode"] = mode            # nets.input_map: how each net's inputs come from the state
    meta["input_map"] = {w: [list(p) for p in input_map(w, mode)] for w in ("a", "G")}
    meta["outputs"] = {"a": "a (6)", "G": "G (6x8) row-major, 48"}
    meta["params"] = {"a": count_params(net_a), "G": count_params(net_G)}
    if base is not None:
        meta["residual"] = residual_mod.record(base)
    if envelope is not None:
        if envelope_mod.check(envelope)["input_mode"] != mode:
            raise ValueError(f"envelope: recorded for input mode {envelope['input_mode']!r}, the G-net's is {mode!r}")
        meta["envelope"] = envelope
    files = {"a": (PDP_FILES["a"], _state_bytes(net_a)), "G": (PDP_FILES["G"], _state_bytes(net_G))}
    return _write_dir(out_dir, files, meta)


def save_direct(out_dir, net, *, arch: str, stateful: bool = False, metrics=None, config=None,
                dataset_meta=None, dataset_sha256=None) -> Path:
    """Write a "direct" model directory (direct.pt, model.json) atomically; returns its path."""
    from tiltctl.learning.direct_nets import DIRECT_ARCHS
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
    mode = meta.get("input_mode", "paper")              # directories from before issue 12: the paper's
    if mode not in INPUT_MODES:
        raise ModelDirError(f"{d / MODEL_JSON}: input_mode {mode!r}, expected one of {INPUT_MODES}; re-run training")
    if meta.get("envelope") is not None:
        try:
            if envelope_mod.check(meta["envelope"])["input_mode"] != mode:
                raise envelope_mod.EnvelopeError(f"envelope.input_mode {meta['envelope']['input_mode']!r} differs "
                                                 f"from the model's {mode!r}")
        except envelope_mod.EnvelopeError as exc:
            raise ModelDirError(f"{d / MODEL_JSON}: {exc}; re-run training") from None
    try:
        res = residual_mod.base_params(meta) is not None
    except residual_mod.ResidualError as exc:
        raise ModelDirError(f"{d / MODEL_JSON}: {exc}; re-run training") from None
    nets = {}
    for which in ("a", "G"):
        nets[which] = make_pdp(arch, which, mode, residual=res)
        _load_state(d, meta, which, nets[which])
    return nets["a"], nets["G"], meta


def load_direct(model_dir):
    """(net, meta) of a "direct" model directory (eval mode)."""
    from tiltctl.learning.direct_nets import DIRECT_ARCHS, make_direct
    d = Path(model_dir)
    meta = read_meta(d, "direct")
    arch = meta.get("arch")
    if arch not in DIRECT_ARCHS:
        raise ModelDirError(f"{d / MODEL_JSON}: arch {arch!r}, expected one of {DIRECT_ARCHS}")
    net = make_direct(arch)
    _load_state(d, meta, "direct", net)
    return net, meta


__all__ = ["ModelDirError", "FORMAT_VERSION", "save_pdp", "load_pdp", "save_direct", "load_direct",
           "read_meta"]
