"""The plant dynamics predictor (PDP) networks of the paper's section V.A, in torch.

Every network maps *physical* inputs to *physical* outputs: the input and output scaling are buffers
of the module (x_mean, x_std, y_mean, y_std), so they are saved, loaded and exported with it.
Training works on the normalised core (``forward_normalized``) so that the loss is well scaled.

Architectures (parameter counts as the paper's Table "Performance comparison"):
  MLP  a: 6 -> 32 -> 16 -> 8 -> 6 (tanh)      942 parameters
  MLP  G: 3 -> 128 -> 64 -> 48 (tanh)       11888
  LSTM a: LSTM(16) -> Dense 6                1574
  LSTM G: LSTM(64) -> Dense 48              20528
The LSTM keeps one bias vector per gate, as Keras counts (torch's nn.LSTM has two).  The paper feeds
each sample as a sequence of length 1 with a zero initial state: then h0 = c0 = 0, so the recurrent
weights and the forget gate cannot affect the output and the "LSTM" is a gated feed-forward layer
h = sigmoid(o) * tanh(sigmoid(i) * tanh(g)).  ``PDPLSTM.step`` offers the stateful variant that carries
(h, c) from one control step to the next.

Inputs (MODEL.md section 6; the paper's section V.A):
  a-net: [phi, theta, psi, phi_dot, theta_dot, psi_dot]  (x[3:6], x[9:12])
  G-net: [phi, theta, psi]                               (x[3:6]); output G row-major (6 x 8 -> 48)

a does not depend on psi (gravity is inertial and the Euler-rate kinematics involve phi and theta
only), but psi is the a-net input with the widest range (+-pi), and a net fed it learns a spurious
dependence that does not generalise from one maneuver to another.  So the a-net keeps the paper's six
inputs and parameter count, and its input scaling gives psi a gain of 1 / IGNORED_INPUT_STD: in
effect zero, in a plain finite constant that exports like any other scaling.  Measured by
`tiltctl reproduce` (seed 0), test MAE without -> with: LSTM a-net 0.026 -> 0.016, MLP 0.014 -> 0.012;
over seeds 0-4 (a study with a 1000x psi scale) the LSTM a-net's validation MAE, the figure that
chose this, went 0.107 -> 0.084.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

A_INPUTS = (3, 4, 5, 9, 10, 11)      # indices into the 12-state
G_INPUTS = (3, 4, 5)
N_A_OUT, N_G_OUT = 6, 48
ARCHS = ("mlp", "lstm")
STD_FLOOR = 1e-12
IGNORED_INPUT_STD = 1e6              # the input scale of an input the output is known not to depend on
A_IGNORED_INPUTS = (2,)              # psi, in the a-net's inputs


class _Scaled(nn.Module):
    """Physical <-> normalised scaling held as buffers."""

    def __init__(self, n_in: int, n_out: int, ignored_inputs: tuple[int, ...] = ()):
        super().__init__()
        self.n_in, self.n_out = n_in, n_out
        self.ignored_inputs = tuple(ignored_inputs)
        self.register_buffer("x_mean", torch.zeros(n_in, dtype=torch.float64))
        self.register_buffer("x_std", torch.ones(n_in, dtype=torch.float64))
        self.register_buffer("y_mean", torch.zeros(n_out, dtype=torch.float64))
        self.register_buffer("y_std", torch.ones(n_out, dtype=torch.float64))

    def set_scaling(self, x: torch.Tensor, y: torch.Tensor) -> None:
        """Standardise each input and output column from training data (std floored)."""
        y = torch.as_tensor(y, dtype=torch.float64)
        self.set_input_scaling(x)
        self.y_mean.copy_(y.mean(0))
        self.y_std.copy_(y.std(0).clamp_min(STD_FLOOR))

    def set_input_scaling(self, x: torch.Tensor) -> None:
        """Standardise each input column from training data; ignored inputs get a zero mean and a
        scale of IGNORED_INPUT_STD."""
        x = torch.as_tensor(x, dtype=torch.float64)
        self.x_mean.copy_(x.mean(0))
        self.x_std.copy_(x.std(0).clamp_min(STD_FLOOR))
        for i in self.ignored_inputs:
            self.x_mean[i], self.x_std[i] = 0.0, IGNORED_INPUT_STD

    def normalize_x(self, x):
        return (x - self.x_mean.to(x.dtype)) / self.x_std.to(x.dtype)

    def normalize_y(self, y):
        return (y - self.y_mean.to(y.dtype)) / self.y_std.to(y.dtype)

    def denormalize_y(self, z):
        return z * self.y_std.to(z.dtype) + self.y_mean.to(z.dtype)

    def forward(self, x):
        """Physical in, physical out: x (B, n_in) -> y (B, n_out)."""
        return self.denormalize_y(self.forward_normalized(self.normalize_x(x)))

    def forward_normalized(self, z):  # pragma: no cover - abstract
        raise NotImplementedError


class PDPMLP(_Scaled):
    """Dense layers with tanh between them and a linear output layer."""

    def __init__(self, n_in: int, hidden: tuple[int, ...], n_out: int, ignored_inputs: tuple[int, ...] = ()):
        super().__init__(n_in, n_out, ignored_inputs)
        sizes = (n_in, *hidden, n_out)
        self.hidden = tuple(hidden)
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))

    def forward_normalized(self, z):
        for layer in self.layers[:-1]:
            z = torch.tanh(layer(z))
        return self.layers[-1](z)


class KerasLSTM(nn.Module):
    """One LSTM layer with a single bias per gate. Gate order i, f, g, o (torch's order)."""

    def __init__(self, n_in: int, hidden: int):
        super().__init__()
        self.n_in, self.hidden_size = n_in, hidden
        self.weight_ih = nn.Parameter(torch.empty(4 * hidden, n_in))
        self.weight_hh = nn.Parameter(torch.empty(4 * hidden, hidden))
        self.bias = nn.Parameter(torch.zeros(4 * hidden))
        nn.init.xavier_uniform_(self.weight_ih)
        nn.init.orthogonal_(self.weight_hh)
        with torch.no_grad():  # forget-gate bias 1, as Keras' unit_forget_bias
            self.bias[hidden:2 * hidden] = 1.0

    def cell(self, x, h, c):
        gates = x @ self.weight_ih.T + h @ self.weight_hh.T + self.bias
        i, f, g, o = gates.chunk(4, dim=-1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, c

    def zero_state(self, batch: int, dtype=torch.float32):
        z = torch.zeros(batch, self.hidden_size, dtype=dtype)
        return z, z.clone()


class PDPLSTM(_Scaled):
    """LSTM(hidden) on a length-1 sequence, then a Dense output layer."""

    def __init__(self, n_in: int, hidden: int, n_out: int, ignored_inputs: tuple[int, ...] = ()):
        super().__init__(n_in, n_out, ignored_inputs)
        self.lstm = KerasLSTM(n_in, hidden)
        self.head = nn.Linear(hidden, n_out)

    def forward_normalized(self, z):
        h, c = self.lstm.zero_state(z.shape[0], z.dtype)
        h, _ = self.lstm.cell(z, h, c)
        return self.head(h)

    def step(self, x, state=None):
        """Stateful variant: one control step with (h, c) carried by the caller (None = reset)."""
        z = self.normalize_x(x)
        h, c = state if state is not None else self.lstm.zero_state(z.shape[0], z.dtype)
        h, c = self.lstm.cell(z, h, c)
        return self.denormalize_y(self.head(h)), (h, c)


INPUT_MODES = ("paper", "wrap")
DEFAULT_INPUT_MODE = "wrap"


def input_map(which: str, mode: str = "paper") -> tuple[tuple[int, str], ...]:
    """The physical inputs of the ``which`` net: (index into the 12-state, transform) each, transform
    "id", "sin" or "cos".  Mode "paper": the state itself (a: A_INPUTS, G: G_INPUTS).  Mode "wrap"
    (issue 12): the G-net takes psi as (sin psi, cos psi), so it is 2 pi-periodic in yaw by
    construction, as G is (the a-net ignores psi already); its first layer gains one input (MLP G
    12016 parameters instead of 11888, LSTM G 20784 instead of 20528)."""
    if mode not in INPUT_MODES:
        raise ValueError(f"input mode: expected one of {INPUT_MODES}, found {mode!r}")
    if which == "a":
        return tuple((i, "id") for i in A_INPUTS)
    if which != "G":
        raise ValueError(f"which: expected 'a' or 'G', found {which!r}")
    if mode == "paper":
        return tuple((i, "id") for i in G_INPUTS)
    return ((3, "id"), (4, "id"), (5, "sin"), (5, "cos"))


def input_features(which: str, mode: str, x12: np.ndarray) -> np.ndarray:
    """The ``which`` net's physical inputs from states x12 (B, 12) (numpy, float64)."""
    x12 = np.asarray(x12)
    fn = {"id": lambda v: v, "sin": np.sin, "cos": np.cos}
    return np.stack([fn[t](x12[:, i]) for i, t in input_map(which, mode)], axis=1)


# The residual PDP (issue 25): the nets learn only the difference from the nominal model,
# a = a_nom + da, G = G_nom + dG, so they start at the nominal model (zero output layer) and need a
# fraction of the paper's width (the difference is small and smooth): one hidden layer each.
RESIDUAL_HIDDEN = {"mlp": {"a": (32,), "G": (32,)}, "lstm": {"a": 8, "G": 16}}


def make_pdp(arch: str, which: str, mode: str = "paper", residual: bool = False) -> _Scaled:
    """The paper's network for ``which`` in {"a", "G"} and ``arch`` in {"mlp", "lstm"}, for the
    input mode ``mode`` (input_map); ``net.input_mode`` records it.  ``residual``: the residual
    PDP's smaller net (RESIDUAL_HIDDEN) with a zero output layer, so it starts at da = 0, dG = 0."""
    if which not in ("a", "G"):
        raise ValueError(f"which: expected 'a' or 'G', found {which!r}")
    n_in = len(input_map(which, mode))
    n_out, ignored = (N_A_OUT, A_IGNORED_INPUTS) if which == "a" else (N_G_OUT, ())
    if arch == "mlp":
        hidden = RESIDUAL_HIDDEN["mlp"][which] if residual else ((32, 16, 8) if which == "a" else (128, 64))
        net = PDPMLP(n_in, hidden, n_out, ignored)
        last = net.layers[-1]
    elif arch == "lstm":
        hidden = RESIDUAL_HIDDEN["lstm"][which] if residual else (16 if which == "a" else 64)
        net = PDPLSTM(n_in, hidden, n_out, ignored)
        last = net.head
    else:
        raise ValueError(f"arch: expected one of {ARCHS}, found {arch!r}")
    if residual:
        with torch.no_grad():
            last.weight.zero_()
            last.bias.zero_()
    net.input_mode = mode
    net.residual = bool(residual)
    return net


def count_params(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())
