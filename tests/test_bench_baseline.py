"""The deterministic bench figures against the committed baseline (tiltctl/bench_baseline.json).

Recomputed here (about half a minute): the exact-model controller's per-step instructions on the
Cortex-M4F firmware under QEMU -icount over a 0.5 s flight, that firmware's ELF section sizes, the
generated sources' bytes, and the callgrind / M4F instruction counts of one seeded net. Every figure
is exact (TOLERANCE is empty): a difference means the code, the generator or the toolchain changed.
After an intended change: ``tiltctl bench --update-baseline`` (or ``python -m tiltctl.bench
--update-baseline``) and commit the new file. Timed figures are never asserted.
"""
from __future__ import annotations

import json

import pytest

from tiltctl.app import bench


@pytest.fixture(scope="module")
def baseline():
    return bench.load_baseline()


def test_baseline_file_is_well_formed(baseline):
    assert set(baseline) >= {"figures", "tolerance", "environment", "comment"}
    figs = baseline["figures"]
    for key in ("m4f_exact_step_instructions_max", "m4f_exact_step_instructions_median",
                "m4f_exact_step_instructions_sum", "m4f_exact_elf_flash_bytes", "m4f_exact_elf_ram_bytes",
                "gen_exact_c_bytes", "net_mlp_a_callgrind_instr_total", "net_mlp_a_m4f_instr"):
        assert key in figs, key
    assert not any(k.endswith(("_per_s", "_us", "wall_s")) for k in figs), "timed figures do not belong here"
    assert all(0 <= t < 0.05 for t in baseline["tolerance"].values())


def test_deterministic_figures_match_baseline(baseline):
    figs = bench.deterministic_figures()
    problems = bench.compare_baseline(figs, baseline)
    env_now = bench.environment()
    env_note = "" if env_now == baseline["environment"] else (
        f"\n(toolchain differs from the baseline's: {baseline['environment']} -> {env_now})")
    assert not problems, ("deterministic figures differ from tiltctl/bench_baseline.json:\n  "
                          + "\n  ".join(problems) + env_note
                          + "\nif the change is intended: tiltctl bench --update-baseline")
    assert figs["m4f_exact_bit_exact"] and figs["net_mlp_a_m4f_bit_mismatches_vs_host"] == 0


def test_compare_and_update(tmp_path, monkeypatch):
    base = {"figures": {"a": 100, "b": 2.5, "ok": True}}
    assert bench.compare_baseline({"a": 100, "b": 2.5, "ok": True}, base) == []
    got = bench.compare_baseline({"a": 101, "ok": False}, base)
    assert any(p.startswith("a: 101") for p in got) and any("b: missing" in p for p in got)
    assert any(p.startswith("ok:") for p in got)
    monkeypatch.setitem(bench.TOLERANCE, "a", 0.02)
    assert bench.compare_baseline({"a": 101, "b": 2.5, "ok": True}, base) == []
    path = bench.write_baseline({"a": 1}, tmp_path / "b.json")
    doc = json.loads(path.read_text())
    assert doc["figures"] == {"a": 1} and doc["tolerance"] == {"a": 0.02} and "environment" in doc


def test_check_baseline_exit_status_is_its_verdict(baseline, monkeypatch, capsys):
    """`tiltctl bench --check-baseline`: exit 0 when every figure equals the baseline's, 1 when one
    differs (the figures themselves are recomputed by the test above; here their comparison's exit)."""
    from tiltctl.app import cli
    figs = dict(baseline["figures"])
    monkeypatch.setattr(bench, "deterministic_figures", lambda **kw: dict(figs))
    assert cli.main(["bench", "--check-baseline", "--json", "--no-progress"]) == 0
    key = "m4f_exact_step_instructions_max"
    figs[key] += 1
    assert cli.main(["bench", "--check-baseline", "--json", "--no-progress"]) == 1
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert doc["baseline_ok"] is False and any(p.startswith(key) for p in doc["baseline_differences"])


SEEDED_NET_HASH_PY = """
import hashlib, sys
from tiltctl.app.benchmarks import nn_bench
out = []
for arch, which in nn_bench.NETS:
    net = nn_bench.make_net(arch, which)
    out.append(hashlib.sha256(b"".join(v.detach().numpy().tobytes() for v in net.state_dict().values())).hexdigest())
print(" ".join(out))
"""


def test_the_seeded_nets_are_the_same_under_every_kernel_dispatch():
    """The bench's seeded nets (whose C bytes and instruction counts the baseline commits) come out
    bit-identical under torch's default and AVX2 kernels (ATEN_CPU_CAPABILITY) and numpy's SIMD
    dispatch off: torch.randn and its mean/std reductions gave other bits under the two (seen here
    with the former make_net)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    flags = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").is_file() else ""
    envs = [{"NPY_DISABLE_CPU_FEATURES": " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f)),
             "ATEN_CPU_CAPABILITY": "default"},
            {"ATEN_CPU_CAPABILITY": "avx2" if " avx2" in flags else "default"}]
    repo = Path(bench.__file__).resolve().parents[2]
    got = []
    for env in envs:
        full = {k: v for k, v in os.environ.items() if k not in ("ATEN_CPU_CAPABILITY", "NPY_DISABLE_CPU_FEATURES")}
        full.update(env, PYTHONPATH=str(repo))
        proc = subprocess.run([sys.executable, "-c", SEEDED_NET_HASH_PY], env=full, capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        got.append(proc.stdout.split())
    assert all(g == got[0] for g in got), dict(zip(map(str, envs), got))
