"""The learned dynamics source for the SMC in float64: a PDP's a-hat and G-hat evaluated fast from
numpy, with the LSTM's (h, c) carried between calls for the stateful variant.

(The paper's stateless nets fly in the SMC through tiltctl.learning.casadi_nets, inlined in the
compiled law; this engine serves the stateful LSTM and the tests.)
"""
from __future__ import annotations

import numpy as np
import torch

from tiltctl.learning.modeldir import load_pdp
from tiltctl.learning.nets import A_INPUTS, G_INPUTS, input_features
from tiltctl.vehicle.params import NOMINAL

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
        from tiltctl.learning.residual import base_params
        if backend not in ("torch", "numpy"):
            raise ValueError(f"backend: expected 'torch' or 'numpy', found {backend!r}")
        self.meta = meta or {}
        self.stateful = bool(stateful)
        self.backend = backend
        if self.stateful and not (hasattr(net_a, "lstm") and hasattr(net_G, "lstm")):
            raise ValueError("stateful=True needs LSTM PDP networks")
        self.name = f"pdp-{self.meta.get('arch', 'nets')}" + (" stateful" if self.stateful else "")
        self.params = NOMINAL                 # the vehicle the controller is for (w_hover, w_max)
        self._g_mode = getattr(net_G, "input_mode", "paper")
        self._a = _DenseF64(copy.deepcopy(net_a), backend)
        self._g = _DenseF64(copy.deepcopy(net_G), backend)
        self._state = None
        self.base = base_params(self.meta)      # a residual PDP: the nets correct this model

    @classmethod
    def from_dir(cls, model_dir, *, stateful: bool | None = None, backend: str = "torch") -> "PDPSource":
        net_a, net_G, meta = load_pdp(model_dir)
        return cls(net_a, net_G, stateful=meta.get("stateful", False) if stateful is None else stateful,
                   meta=meta, backend=backend)

    def reset(self, batch: int = 1) -> None:
        """Back to zero state (for any batch size: the state is sized on the first call)."""
        self._state = None

    def affine(self, x: np.ndarray):
        x = np.asarray(x, dtype=np.float64)
        single = x.ndim == 1
        if single:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != 12:
            raise ValueError(f"x: expected shape (12,) or (B, 12), found {np.shape(x)}")
        xa = np.concatenate([x[:, 3:6], x[:, 9:12]], axis=1)        # A_INPUTS
        xg = (np.ascontiguousarray(x[:, 3:6]) if self._g_mode == "paper"        # G_INPUTS
              else np.ascontiguousarray(input_features("G", self._g_mode, x)))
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
        if self.base is not None:
            from tiltctl.learning.residual import base_affine
            a_b, g_b = base_affine(x, self.base)
            a, g = a + a_b, g + g_b
        return (a[0], g[0]) if single else (a, g)
