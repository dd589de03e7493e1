"""Building the controllers that ``tiltctl simulate`` and the experiments fly, by name.

Every controller has ``reset(batch)`` and ``command(x (B,12), ref (B,18)) -> (u (B,8), status (B,), s (B,6))``.
"""
from __future__ import annotations

from pathlib import Path

from tiltctl.common.paths import build_path
from tiltctl.control.smc import SMC, Gains
from tiltctl.vehicle.params import NOMINAL

CONTROLLERS = ("smc", "neural-smc", "direct")
PDP_NETS = ("mlp", "lstm")
DIRECT_NETS = ("mlp", "lstm", "transformer")


def default_model_dir(controller: str, net: str) -> Path:
    kind = "pdp" if controller == "neural-smc" else "direct"
    return build_path("models", f"{kind}-{net}")


def is_stateful(ctrl) -> bool:
    """True for a controller that carries state from one step to the next (the SMC's slew-aware
    allocation, or a stateful dynamics source): it must then be stepped one step at a time."""
    if hasattr(ctrl, "stateful"):
        return bool(ctrl.stateful)
    return bool(getattr(getattr(ctrl, "source", None), "stateful", False))


def neural_source(model_dir, stateful: bool | None = None, outside: str = "fly"):
    """The PDP of a model directory as a dynamics source: inlined CasADi nets for the paper's
    stateless nets, the float64 engine with carried state for the stateful LSTM variant. The source
    carries the model's validity envelope (None for a model without one) and the policy beyond it
    (``outside``: "fly" flags the step, "safe" gives the safe output), which the SMC applies."""
    from tiltctl.learning.casadi_nets import SymbolicPDPSource    # torch: imported only when flown
    from tiltctl.learning.envelope import Envelope
    from tiltctl.learning.modeldir import load_pdp
    from tiltctl.learning.pdp_source import PDPSource
    from tiltctl.learning.residual import base_params
    net_a, net_g, meta = load_pdp(model_dir)
    if stateful if stateful is not None else meta.get("stateful", False):
        src = PDPSource(net_a, net_g, stateful=True, meta=meta)
    else:
        base = base_params(meta)
        src = SymbolicPDPSource(net_a, net_g, f"pdp-{meta['arch']}" + ("-residual" if base else ""), base)
    src.envelope, src.outside = Envelope.from_meta(meta), outside
    return src


def resolve(controller: str, net: str | None = None, model_dir=None) -> tuple[str | None, Path | None]:
    """(net, model directory) that ``make`` will fly. A model directory says which net it holds:
    a --net that disagrees with it is an error, and without --net the directory's net is flown."""
    if controller == "smc":
        if net:
            raise ValueError("--net applies to --controller neural-smc or direct, not smc")
        return None, None
    if controller not in CONTROLLERS:
        raise ValueError(f"--controller: expected one of {', '.join(CONTROLLERS)}, found {controller!r}")
    allowed = PDP_NETS if controller == "neural-smc" else DIRECT_NETS
    if net is not None and net not in allowed:
        raise ValueError(f"--net: {controller} takes one of {', '.join(allowed)}, found {net!r}")
    if model_dir is None:
        net = net or "lstm"
        return net, default_model_dir(controller, net)
    from tiltctl.learning.modeldir import read_meta
    kind = "pdp" if controller == "neural-smc" else "direct"
    arch = read_meta(model_dir, kind)["arch"]
    if net is not None and net != arch:
        raise ValueError(f"--net {net} disagrees with --model {model_dir}, which holds a {arch} {kind} model; "
                         f"drop --net (the directory says which net it holds) or pass a {net} model")
    return arch, Path(model_dir)


def make(controller: str, net: str | None = None, model_dir=None, gains: Gains | None = None,
         model_params=None):
    """The controller ``controller`` flying ``net`` from ``model_dir`` (see ``resolve``);
    ``model_params`` (VehicleParams): the exact SMC's own model instead of the nominal one (the
    "oracle", told the vehicle's true parameters)."""
    net, model_dir = resolve(controller, net, model_dir)
    if model_params is not None and controller != "smc":
        raise ValueError(f"model_params: the model of the exact SMC (--controller smc), not of {controller}")
    if controller == "smc":
        return SMC(gains=gains, params=model_params or NOMINAL)
    if controller == "neural-smc":
        return SMC(source=neural_source(model_dir), gains=gains, params=NOMINAL)
    from tiltctl.learning.direct_controller import DirectController
    return DirectController.from_dir(model_dir)
