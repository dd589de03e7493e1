"""Exported controllers shared by the test files of a run, keyed by their content.

Each call exports afresh (so every run tests the current generator), then keeps the export in
``build/gen/tests/<name>-<hash>``: the hash of every file it wrote (the manifest without what
names the export's provenance only: the folders ``out_dir`` and ``model_dir`` and the model's
``created_utc``). Test files that export the same controller
then fly one and the same folder, and what hil/build.py and hil/sil.py build from a folder (keyed by
its path, rebuilt by make when a file changes) is built once per run instead of once per file; a
folder of the same content from an earlier run is reused as it is (its builds are then up to date).

A kept folder is never written again: a test that edits a controller copies it first
(test_verdicts.variant), and a test that re-exports into its folder uses a folder of its own.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from tiltctl.common.paths import build_path

_memo: dict = {}


def content_key(gen: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(q for q in Path(gen).rglob("*") if q.is_file()):
        data = p.read_bytes()
        if p.name == "manifest.json" and p.parent == Path(gen):
            man = json.loads(data)
            man.pop("out_dir", None)
            man.pop("model_dir", None)
            (man.get("model_meta") or {}).pop("created_utc", None)
            data = json.dumps(man, sort_keys=True).encode()
        h.update(str(p.relative_to(gen)).encode() + b"\0" + data + b"\0")
    return h.hexdigest()[:16]


def keep(gen: Path, name: str) -> Path:
    """Move the export ``gen`` to its content-keyed folder (or drop it when that folder exists)."""
    dst = build_path("gen", "tests", f"{name}-{content_key(gen)}")
    if dst.is_dir():
        shutil.rmtree(gen)
        return dst
    try:
        os.rename(gen, dst)
    except OSError:                      # another worker kept the same content first
        if not dst.is_dir():
            raise
        shutil.rmtree(gen)
    return dst


def exported(name: str, model=None, **options) -> Path:
    """``tiltctl.app.export.export(model, <folder>, **options)`` kept by content (once per process
    for the same name, model and options)."""
    memo_key = (name, str(model), tuple(sorted(options.items())))
    if memo_key not in _memo:
        from tiltctl.app import export
        root = build_path("gen", "tests")
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=root))
        export.export(model, tmp, **options)
        _memo[memo_key] = keep(tmp, name)
    return _memo[memo_key]


def exact_gen() -> Path:
    """The exact-model controller (tiltctl export --exact)."""
    return exported("exact", None, exact=True)
