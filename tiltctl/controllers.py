"""Building the controllers that ``tiltctl simulate`` and the experiments fly, by name.

Every controller has ``reset(batch)`` and ``command(x (B,12), ref (B,18)) -> (u (B,8), status (B,), s (B,6))``.
"""
from __future__ import annotations

from pathlib import Path

from .params import NOMINAL
from .smc import SMC, Gains

CONTROLLERS = ("smc", "neural-smc", "direct")
PDP_NETS = ("mlp", "lstm")
DIRECT_NETS = ("mlp", "lstm", "transformer")
MODELS_DIR = Path("build") / "models"


def default_model_dir(controller: str, net: str) -> Path:
    kind = "pdp" if controller == "neural-smc" else "direct"
    return MODELS_DIR / f"{kind}-{net}"


class StatefulPDP:
    """The stateful LSTM PDP (h, c carried across control steps) as an SMC dynamics source."""

    def __init__(self, source, name: str):
        self._src, self.name, self.params = source, name, NOMINAL

    def reset(self, batch: int = 1) -> None:
        self._src.reset()

    def affine(self, x):
        return self._src.affine(x)


def neural_source(model_dir, stateful: bool | None = None):
    """The PDP of a model directory as a dynamics source: inlined CasADi nets for the paper's
    stateless nets, torch with carried state for the stateful LSTM variant."""
    from .casadi_nets import SymbolicPDPSource
    from .modeldir import PDPSource, load_pdp
    net_a, net_g, meta = load_pdp(model_dir)
    name = f"pdp-{meta['arch']}"
    if stateful if stateful is not None else meta.get("stateful", False):
        return StatefulPDP(PDPSource(net_a, net_g, stateful=True, meta=meta), name + " stateful")
    return SymbolicPDPSource(net_a, net_g, name)


def make(controller: str, net: str | None = None, model_dir=None, gains: Gains | None = None):
    if controller == "smc":
        return SMC(gains=gains, params=NOMINAL)
    if controller not in CONTROLLERS:
        raise ValueError(f"--controller: expected one of {', '.join(CONTROLLERS)}, found {controller!r}")
    allowed = PDP_NETS if controller == "neural-smc" else DIRECT_NETS
    net = net or "lstm"
    if net not in allowed:
        raise ValueError(f"--net: {controller} takes one of {', '.join(allowed)}, found {net!r}")
    model_dir = Path(model_dir) if model_dir else default_model_dir(controller, net)
    if controller == "neural-smc":
        return SMC(source=neural_source(model_dir), gains=gains, params=NOMINAL)
    from .direct_nets import DirectController
    return DirectController.from_dir(model_dir)
