"""codegen.bundle with PDP networks: the controller artefact from a model directory.

The nets here are not trained (that is slow and not what is tested): they are the paper's
architectures with small random weights and the output scaling set so that a(x) and G(x) are the
nominal model's hover values plus a small attitude-dependent part.  That is enough to check the
glue: the a-net/G-net input picking, the row-major -> column-major conversion of G (the G part
that varies is not symmetric under a mix-up), the status rules against tiltctl.smc.SMC with
tiltctl.learning.pdp_source.PDPSource, the LSTM state carried in tilt_ctl_t, the manifest and the export.
"""
from __future__ import annotations

import json
import stat

import numpy as np
import pytest
import torch

from codegen import bundle, runtime
from tiltctl.app import export
from tiltctl.common import toolchain
from tiltctl.vehicle import model, trajectory
from tiltctl.learning import modeldir, nets, pdp_source
from tiltctl.control import smc

DT = 1e-3
# ~34 float32 ulp of each output's scale (measured: 2e-7 a, 6e-7 G). The activations enter it through
# their ulp bounds times the layers' gains: the fast kernel's table tanh/sigmoid (<= 1.003 / 1.084 ulp,
# tilt_math.h) are tighter than the reference kernel's tilt_tanhf/tilt_sigmoidf (1.33 / 2.48 ulp) and its
# fmaf sums round once per MAC instead of twice, so the bound set for the reference kernel holds for
# both, unchanged (measured, trained PDP nets, fast: a 2.2e-7 / 3.7e-7, G 2.4e-7 / 2.3e-7, LSTM / MLP).
SCALED_ERR_MAX = 4e-6


class _Source:
    """PDPSource with the reset(batch) signature SMC.reset calls."""

    def __init__(self, inner):
        self.inner, self.name = inner, "pdp"

    def reset(self, batch: int = 1) -> None:
        self.inner.reset()

    def affine(self, x):
        return self.inner.affine(x)


def _make_nets(arch: str, zero_row: int | None = None, seed: int = 0, mode: str = "paper"):
    torch.manual_seed(seed)
    a0, g0 = model.affine(np.zeros(12))
    net_a, net_g = nets.make_pdp(arch, "a", mode), nets.make_pdp(arch, "G", mode)
    rng = np.random.default_rng(seed)
    with torch.no_grad():
        for net, y0, spread in ((net_a, a0, 0.5), (net_g, g0.reshape(-1), None)):
            net.x_mean.zero_()
            net.x_std.fill_(0.5)
            net.y_mean.copy_(torch.as_tensor(y0, dtype=torch.float64))
            if spread is None:   # G: relative variation of each entry, 2 % of the largest in its row
                rows = np.abs(g0).max(axis=1, keepdims=True) * np.ones((6, 8))
                std = 0.02 * rows.reshape(-1)
            else:
                std = np.full(len(y0), spread)
            std = std * (1.0 + rng.uniform(0, 1, len(std)))
            if zero_row is not None and net is net_g:
                std[8 * zero_row: 8 * zero_row + 8] = 0.0
                net.y_mean[8 * zero_row: 8 * zero_row + 8] = 0.0
            net.y_std.copy_(torch.as_tensor(std, dtype=torch.float64))
    return net_a, net_g


@pytest.fixture(scope="module", params=["mlp", "lstm"])
def arch(request):
    return request.param


def _build(tmp, arch, *, stateful=False, zero_row=None, kernel="fast", mode="paper"):
    net_a, net_g = _make_nets(arch, zero_row, mode=mode)
    mdir = modeldir.save_pdp(tmp / "model", net_a, net_g, arch=arch, stateful=stateful)
    out = tmp / "gen"
    man = export.export(mdir, out, kernel=kernel)
    from hil.sil import SilController
    return mdir, out, man, SilController


def _states(n, seed=0):
    rng = np.random.default_rng(seed)
    tr = trajectory.maneuver(3)
    ks = np.arange(n) * 7
    t32 = (ks.astype(np.float32) * np.float32(DT)).astype(float)
    ref = np.stack([tr.evaluate(t) for t in t32])
    x = np.concatenate([ref[:, :6] + rng.normal(0, [.3, .3, .3, .1, .1, .1], (n, 6)),
                        ref[:, 6:12] + rng.normal(0, 0.5, (n, 6))], axis=1).astype(np.float32).astype(float)
    return tr, ks, ref, x


def _traj(tr):
    return {f: np.asarray(getattr(tr, f)) for f in ("amplitude", "frequency", "phase", "offset")}


@pytest.mark.parametrize("arch, stateful, mode, kernel",
                         [("mlp", False, "paper", "fast"), ("lstm", False, "paper", "fast"),
                          ("lstm", True, "paper", "fast"), ("mlp", False, "wrap", "fast"), ("lstm", True, "wrap", "fast"),
                          ("mlp", False, "paper", "reference"), ("lstm", False, "wrap", "reference")],
                         ids=["mlp", "lstm", "lstm-stateful", "mlp-wrap", "lstm-stateful-wrap", "mlp-reference",
                              "lstm-wrap-reference"])
def test_net_controller_matches_python(tmp_path, arch, stateful, mode, kernel):
    """The C controller against the Python SMC with the float64 PDPSource, step by step; "wrap": the
    G-net takes psi as (sin, cos), in the C glue (one tilt_sincosf) and in Python (nets.input_map);
    both net kernels (fast: fmaf chains and table activations; reference)."""
    mdir, out, man, SilController = _build(tmp_path, arch, stateful=stateful, mode=mode, kernel=kernel)
    assert json.loads((mdir / "model.json").read_text())["input_mode"] == mode
    glue = (out / "tilt_ctl_model.c").read_text()
    assert ("tilt_sincosf(x12[5], &sin5, &cos5);" in glue and "sin5, cos5}" in glue) == (mode == "wrap")
    assert man["model_meta"]["input_mode"] == mode
    assert man["source"] == "nets" and set(man["nets"]) == {"a", "G"} and man["kernel"] == kernel
    # Each output's C-vs-onnxruntime error in units of its scale: a few float32 roundings of the
    # O(1) normalised core (eps 1.2e-7) times the layer sums' conditioning; absolute errors would not
    # bind on the G-net, whose outputs are ~1e-5.
    errs = {k: man["nets"][k]["max_scaled_err_c_vs_ort"] for k in ("a", "G")}
    print(f"[C vs onnxruntime, scaled error: {errs}]")
    assert all(0 <= e < SCALED_ERR_MAX for e in errs.values()), errs
    assert man["nets"]["G"]["stateful"] == stateful
    for name in man["files"]:
        assert stat.S_IMODE((out / name).stat().st_mode) == 0o444
    assert (out / "pdp_a.onnx").is_file() and (out / "manifest.json").is_file()
    assert man["ram_bytes"] == 120 + (8 * (16 + 64) if stateful else 0)
    assert man["flash_const_bytes"] > 4 * 0.9 * (942 + 11888 if arch == "mlp" else 0)
    ctl = SilController(out)
    assert ctl.ctl_size == man["ram_bytes"]
    tr, ks, ref, x = _states(300)
    assert ctl.init(_traj(tr), DT) == 0
    inner = pdp_source.PDPSource.from_dir(mdir)
    assert inner.stateful == stateful
    py = smc.SMC(source=_Source(inner))
    py.reset(1)
    x[50, 0] = np.nan            # rejected: the LSTM still steps (on zeros) in both
    w_rel = beta_abs = 0.0
    statuses = []
    for i, k in enumerate(ks):
        st, w, beta, s = ctl.step(int(k), x[i, :6], x[i, 6:])
        u, st_py, s_py = py.command(x[i:i + 1], ref[i:i + 1])
        assert st == st_py[0], (i, st, st_py)
        statuses.append(st)
        if st >= 0:
            # w^2 against the step's largest w^2: the slew-aware w^2 is a projection that can cancel,
            # so a rotor far from its reachable tilt has a small w with the others' absolute error
            w2 = u[0, :4] ** 2
            w_rel = max(w_rel, float(np.max(np.abs(w.astype(float) ** 2 - w2)) / max(w2.max(), 1.0)))
            beta_abs = max(beta_abs, float(np.max(np.abs(beta - u[0, 4:]))))
    assert smc.STATUS_REJECTED in statuses and smc.STATUS_OK in statuses
    # float32 nets (C) vs float64 nets (torch) + the float32 law: ~1e-5 relative seen
    print(f"[max |dw^2| / max w^2 {w_rel:.3g}, max |d beta| {beta_abs:.3g} rad]")
    assert w_rel < 2e-5 and beta_abs < 1e-4, (w_rel, beta_abs)   # measured <= 2e-6, 3e-6


def test_g_row_major_conversion_is_needed(tmp_path):
    """The same controller with G handed over without conversion would differ: check that the
    G-net's varying part is not symmetric under the mix-up (so the test above would catch it)."""
    _, g = _make_nets("mlp")
    with torch.no_grad():
        y = g.double()(torch.tensor([[0.3, -0.2, 0.5]], dtype=torch.float64)).numpy().reshape(6, 8)
    mixed = y.reshape(-1).reshape(8, 6).T
    assert np.abs(mixed - y).max() > 0.1 * np.abs(y).max()


def test_zero_g_row_gives_singular(tmp_path):
    mdir, out, man, SilController = _build(tmp_path, "mlp", zero_row=2)
    ctl = SilController(out)
    tr, ks, ref, x = _states(20, seed=2)
    assert ctl.init(_traj(tr), DT) == 0
    py = smc.SMC(source=_Source(pdp_source.PDPSource.from_dir(mdir)))
    safe = ctl.safe_output()
    for i, k in enumerate(ks):
        st, w, beta, s = ctl.step(int(k), x[i, :6], x[i, 6:])
        _, st_py, _ = py.command(x[i:i + 1], ref[i:i + 1])
        assert st == st_py[0] == smc.STATUS_SINGULAR
        assert np.array_equal(w, safe[0]) and np.array_equal(beta, safe[1]) and not s.any()


def test_bundle_is_reproducible_and_strict(tmp_path):
    net_a, net_g = _make_nets("mlp")
    mdir = modeldir.save_pdp(tmp_path / "model", net_a, net_g, arch="mlp")
    f1, m1 = bundle.generate(export.model_spec(mdir)[0])
    f2, m2 = bundle.generate(export.model_spec(mdir)[0])
    assert f1 == f2 and m1 == m2
    assert "selftest/pdp_a_selftest.c" in f1 and not [k for k in m1["c_sources"] if "selftest" in k]
    assert "tilt_ctl.c" not in f1 and m1["runtime"]["sources"] == ["tilt_ctl.c", "tilt_traj.c", "tilt_math.c"]
    for k in ("tilt_ctl_model.c", "tilt_ctl_model.h", "tilt_smc_law.c", "tilt_nn_pdp_a.c"):
        assert "AUTOGENERATED — DO NOT EDIT" in f1[k]
    assert f"#if TILT_RUNTIME_ABI != {runtime.RUNTIME_ABI}" in f1["tilt_ctl_model.h"]
    assert f"#define TILT_CTL_MODEL_GENERATED_ABI {runtime.CTL_MODEL_ABI}" in f1["tilt_ctl_model.h"]
    assert m1["onnx_sha256"]["a"] and m1["versions"]["torch"] and m1["nets"]["G"]["macs"] == 3 * 128 + 128 * 64 + 64 * 48
    d = tmp_path / "gen"
    export.write_tree(d, f1)
    srcs = [d / f for f in m1["c_sources"]] + [toolchain.FIRMWARE / f for f in m1["runtime"]["sources"]]
    toolchain.compile_host_shared(srcs, d / "lib.so", include_dirs=[d, toolchain.FIRMWARE])
    toolchain.require(toolchain.ARM_CC)
    for f in m1["c_sources"]:
        toolchain.compile_arm_object(d / f, d / (f + ".o"), include_dirs=[d, toolchain.FIRMWARE])
    # the nets' self-tests still build and pass from the subfolder
    for st in m1["selftests"]:
        net = st.split("/")[-1].replace("_selftest.c", "")
        exe = toolchain.compile_host_exe([d / st, d / f"tilt_nn_{net}.c", toolchain.FIRMWARE / "tilt_math.c"],
                                         d / net, include_dirs=[d, toolchain.FIRMWARE])
        import subprocess
        assert subprocess.run([str(exe)]).returncode == 0
    man = json.loads(json.dumps(m1))      # JSON-able
    assert man["files"]["tilt_ctl_model.c"]


def test_export_over_an_older_export_removes_its_stale_files(tmp_path):
    """A controller folder from an older generator (here: one that still wrote tilt_ctl.c/.h, now in the
    runtime) is re-exported: the stale files go, or the build would compile them and include them
    before the runtime's; a folder of unknown C is refused."""
    from hil import build, sil
    from tiltctl.common.paths import FIRMWARE
    out = tmp_path / "exact"
    export.exact_controller(out)
    for name in ("tilt_ctl.c", "tilt_ctl.h"):             # compilable copies, as an old export had them
        (out / name).write_text((FIRMWARE / name).read_text())
    (out / "old_net.onnx").write_bytes(b"x")
    build.build_firmware("host", out)                     # a build tree whose make deps name out/tilt_ctl.c
    (out / "tilt_ctl.c").write_text("#error stale\n")
    (out / "tilt_ctl.h").write_text("#error stale\n")
    export.export(None, out, exact=True, measure=False)
    names = sorted(p.name for p in out.iterdir())
    assert "tilt_ctl.c" not in names and "tilt_ctl.h" not in names and "old_net.onnx" not in names
    written = json.loads((out / "manifest.json").read_text())["written"]
    assert sorted({w.split("/")[0] for w in written}) == names     # cmake/float_abi_check.c: a subfolder
    sil.SilController(out)                                 # builds: no stale file shadows the runtime's
    build.build_firmware("host", out)                     # and the firmware, without the old tree's deps
    alien = tmp_path / "alien"
    alien.mkdir()
    (alien / "mine.c").write_text("int x;\n")
    with pytest.raises(ValueError, match="not a tiltctl export folder"):
        export.export(None, alien, exact=True, measure=False)
    assert (alien / "mine.c").read_text() == "int x;\n"
