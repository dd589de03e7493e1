"""What every part of ``tiltctl reproduce`` receives: the run's folder and mode (``Context``), the
check record of its verdicts, and the paper's data set read back from the folder."""
from __future__ import annotations

import dataclasses
from pathlib import Path


@dataclasses.dataclass
class Context:
    out: Path
    quick: bool
    progress: bool
    results: dict = dataclasses.field(default_factory=dict)
    shared: dict = dataclasses.field(default_factory=dict)     # objects cached within one process

    @property
    def duration(self) -> float:
        """Flight time of the evaluation flights (the paper does not state it)."""
        return 5.0 if self.quick else 100.0


def make_context(out: str, quick: bool, progress: bool) -> Context:
    return Context(Path(out), quick, progress)


def check(name: str, ok: bool, detail: str = "", applies: bool = True) -> dict:
    """One verdict of the job. ``applies=False``: measured and shown, but not a verdict in this mode
    (--quick trains for a few epochs: its nets are not meant to fly every seed)."""
    return {"name": name, "ok": bool(ok) or not applies, "applies": applies, "detail": detail}


def paper_dataset(ctx: Context):
    """The paper's data set of stage 'data', read back from the run's folder (once per process)."""
    if "dataset" not in ctx.shared:
        from tiltctl.learning import dataset
        ctx.shared["dataset"] = dataset.load(ctx.out / "data")
    return ctx.shared["dataset"]
