"""Building the controllers that ``tiltctl simulate`` and the experiments fly, by name."""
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


def make(controller: str, net: str | None = None, model_dir=None, gains: Gains | None = None):
    """The controller object (``reset(batch)``, ``command(x, ref) -> (u, status, s)``)."""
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
        from .modeldir import PDPSource, load_pdp
        net_a, net_g, meta = load_pdp(model_dir)
        return SMC(source=PDPSource(net_a, net_g, meta), gains=gains, params=NOMINAL)
    from .direct_nets import DirectController
    return DirectController.load(model_dir)
