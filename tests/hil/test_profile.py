"""hil/profile.py: the per-part profile of the M4F step from QEMU's execution log, and its cycle estimate.

Real parts only: the exported exact-model controller and a controller with untrained LSTM PDP nets,
built with arm-none-eabi-gcc, flown under qemu-system-arm -icount; a missing tool fails the test.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from tiltctl.app import export
from tiltctl.control import smc
from hil import profile as prof_mod
from hil.build import build_firmware
from hil.profile import Block, CycleModel, ProfileError
from hil_support import require_tool

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "codegen"))
from random_nets import make_net  # noqa: E402  (tests/codegen: untrained PDP nets)

N_STEPS = 40


@pytest.fixture(scope="module")
def exact_gen():
    from shared_gen import exact_gen
    return exact_gen()


@pytest.fixture(scope="module")
def lstm_gen(tmp_path_factory):
    from tiltctl.learning.modeldir import save_pdp
    model = save_pdp(tmp_path_factory.mktemp("prof_model") / "pdp-lstm", make_net("lstm", "a", 1),
                     make_net("lstm", "G", 2), arch="lstm")
    from shared_gen import exported
    return exported("lstm", model, measure=False, kernel="reference")    # the kernel that calls its activations


@pytest.fixture(scope="module")
def lstm_fast_gen(tmp_path_factory):
    from tiltctl.learning.modeldir import save_pdp
    model = save_pdp(tmp_path_factory.mktemp("prof_model_fast") / "pdp-lstm", make_net("lstm", "a", 1),
                     make_net("lstm", "G", 2), arch="lstm")
    from shared_gen import exported
    return exported("lstm", model, measure=False, kernel="fast")


def _profile(gen, tmp_path_factory):
    require_tool("qemu-system-arm")
    require_tool("arm-none-eabi-addr2line")
    elf = build_firmware("m4f", gen)
    return prof_mod.profile(elf, gen, N_STEPS, work_dir=tmp_path_factory.mktemp("prof_work")), elf


@pytest.fixture(scope="module")
def exact_profile(exact_gen, tmp_path_factory):
    return _profile(exact_gen, tmp_path_factory)


@pytest.fixture(scope="module")
def lstm_profile(lstm_gen, tmp_path_factory):
    return _profile(lstm_gen, tmp_path_factory)


def test_parts_add_up_to_the_measured_step(exact_profile):
    prof, _ = exact_profile
    assert prof["steps_profiled"] == N_STEPS
    assert sum(prof["parts"].values()) == prof["total"] > 0
    assert sum(prof["max_step"]["parts"].values()) == prof["max_step"]["total"] == prof["step_instructions_max"]
    assert set(prof["parts"]) == {"model (a, G)", "model glue", "smc law", "cholesky solve", "trajectory", "controller glue",
                                  "measurement"}
    assert prof["parts"]["measurement"] <= 8          # the two SysTick reads and the calls around them
    assert {"mavlink parse", "mavlink pack", "uart"} <= set(prof["link"]["parts"])
    assert sum(prof["link"]["parts"].values()) == prof["link"]["total"]
    assert json.loads(json.dumps(prof)) == prof       # the JSON the CLI prints


def test_call_counts_follow_the_law_and_the_nets(exact_profile, lstm_profile, exact_gen, lstm_gen):
    """The shadow call stack counts every call of the step: 6 sincos (trajectory), 4 atan2 (law; its
    6 tanh are the inline table kernel, which calls tilt_tanhf only for |x| >= 9, never on this
    flight), 6 + 6 + 4 + 4 x 2 square roots (row norms, the 6x6 and the "ls" fit's 4x4 Cholesky
    pivots, |v_pair| and w), 4 sincos (the "ls" allocation's reachable tilts), and the exact model's
    straight-line CasADi code calls sincos once per call in its source (an angle's sin and cos paired);
    the LSTM nets (hidden 16 and 64, sequence length 1, the reference kernel) add 2 sigmoids and 2 tanh
    per hidden unit, and their glue one sincos per angle it feeds as (sin, cos)."""
    assert smc.ALLOCATION == "ls"          # the counts below are the default law's
    exact, _ = exact_profile
    model_src = (exact_gen / "tilt_model_affine.c").read_text()
    expected = {"tilt_sincosf": 6 + 4 + model_src.count("tilt_sincosf("), "tilt_sinf": None,
                "tilt_cosf": model_src.count("tilt_cosf(") or None, "tilt_tanhf": None, "tilt_atan2f": 4,
                "tilt_sqrtf": 24}
    assert {k: exact["calls"].get(k) for k in expected} == expected
    lstm, _ = lstm_profile
    assert lstm["calls"]["tilt_sigmoidf"] == 2 * (16 + 64)
    assert lstm["calls"]["tilt_tanhf"] == 2 * (16 + 64)
    glue = (lstm_gen / "tilt_ctl_model.c").read_text()
    assert lstm["calls"]["tilt_sincosf"] == 6 + 4 + glue.count("tilt_sincosf(") and lstm["calls"].get("tilt_sinf") is None
    assert lstm["calls"].get("tilt_cosf") is None


def test_net_parts_and_activations_apart(lstm_profile, exact_profile):
    lstm, _ = lstm_profile
    exact, _ = exact_profile
    for net in ("pdp_a", "pdp_g"):
        assert lstm["parts"][f"{net} dense"] > 0 and lstm["parts"][f"{net} activations"] > 0
    # each activation call costs at least its callee's own instructions (tens), all counted for the net
    act = lstm["parts"]["pdp_a activations"] + lstm["parts"]["pdp_g activations"]
    assert act >= 20 * 4 * (16 + 64)
    # the law, the solve and the trajectory are the same code in both controllers
    for part in ("cholesky solve", "trajectory"):
        assert abs(lstm["parts"][part] - exact["parts"][part]) <= 0.05 * exact["parts"][part]


def test_activation_calls_count_for_their_net_wherever_the_call_is(lstm_profile, monkeypatch, tmp_path):
    """Even when no line of a net is marked as activations (an emitter without op comments), the
    instructions of tilt_sigmoidf/tilt_tanhf called from a net are that net's activations."""
    lstm, elf = lstm_profile
    monkeypatch.setattr(prof_mod, "net_line_parts",
                        lambda src: {i: "dense" for i in range(1, 1 + len(src.read_text().splitlines()))})
    p = prof_mod.profile(elf, lstm["gen_dir"], 3, work_dir=tmp_path)
    act = p["parts"]["pdp_a activations"] + p["parts"]["pdp_g activations"]
    net_calls = p["calls"]["tilt_sigmoidf"] + p["calls"]["tilt_tanhf"] - 6
    assert 20 <= act / net_calls <= 120, (act, net_calls)      # tens of instructions per call
    assert p["parts"]["pdp_g dense"] > lstm["parts"]["pdp_g dense"]   # the loop around them moved


def test_fast_kernel_inline_activations_count_for_their_net(lstm_fast_gen, lstm_profile, tmp_path):
    """The fast kernel inlines tilt_math.h's table kernels: no call, but their inline chain puts them in
    the net's activations; the parts still add up to the measured step."""
    require_tool("qemu-system-arm")
    elf = build_firmware("m4f", lstm_fast_gen)
    p = prof_mod.profile(elf, lstm_fast_gen, 5, work_dir=tmp_path)
    assert sum(p["parts"].values()) == p["total"]
    for net in ("pdp_a", "pdp_g"):
        assert p["parts"][f"{net} dense"] > 0 and p["parts"][f"{net} activations"] > 0
    ref, _ = lstm_profile
    # the same 2 * 4 * (16 + 64) table evaluations, at least ~10 instructions each, fewer than the calls
    act = p["parts"]["pdp_a activations"] + p["parts"]["pdp_g activations"]
    ref_act = ref["parts"]["pdp_a activations"] + ref["parts"]["pdp_g activations"]
    assert 10 * 4 * (16 + 64) <= act < ref_act


def test_fast_kernel_activations_folded_into_dense_stores_count_as_activations(tmp_path_factory, monkeypatch):
    """An MLP's tanh sits in its dense layers' stores (the fast kernel folds it there): only the
    inline chain tells it apart from the sums."""
    from tiltctl.learning.modeldir import save_pdp
    require_tool("qemu-system-arm")
    model = save_pdp(tmp_path_factory.mktemp("prof_model_mlp") / "pdp-mlp", make_net("mlp", "a", 1),
                     make_net("mlp", "G", 2), arch="mlp")
    gen = tmp_path_factory.mktemp("prof_mlp_fast")
    export.export(model, gen, measure=False, kernel="fast")
    elf = build_firmware("m4f", gen)
    p = prof_mod.profile(elf, gen, 3, work_dir=tmp_path_factory.mktemp("w1"))
    assert sum(p["parts"].values()) == p["total"]
    # 32 + 16 + 8 and 128 + 64 tanh, ~20 instructions each
    assert p["parts"]["pdp_a activations"] >= 10 * 56 and p["parts"]["pdp_g activations"] >= 10 * 192
    monkeypatch.setattr(prof_mod, "_INLINE_ACTIVATIONS", ())        # without the inline rule: all dense
    q = prof_mod.profile(elf, gen, 3, work_dir=tmp_path_factory.mktemp("w2"))
    assert q["parts"].get("pdp_g activations", 0) < 0.1 * p["parts"]["pdp_g activations"]
    assert q["parts"]["pdp_g dense"] > p["parts"]["pdp_g dense"]


def test_budget_profile_is_ready_for_the_budget_json(exact_gen, tmp_path):
    p = prof_mod.budget_profile(exact_gen, 5, work_dir=tmp_path)
    assert sum(p["parts"].values()) == p["total"] > 0 and p["steps_profiled"] == 5
    assert p["step_cycles_estimate"] > 0 and "ESTIMATE" in p["unit"]
    json.dumps(p)                                           # JSON-able as it is


def test_a_count_that_does_not_match_the_firmware_is_refused(exact_profile, tmp_path):
    """Run the attribution again on a fresh log with the reported costs off by one: ProfileError."""
    _, elf = exact_profile
    log = tmp_path / "exec.log"
    res = prof_mod.traced_flight(elf, log, 5)
    blocks, chunks = prof_mod.read_exec_log(log)
    twin = prof_mod.debug_twin(elf, exact_profile[0]["gen_dir"])
    code = prof_mod.CodeMap(twin, elf)
    att = prof_mod.attribute(blocks, chunks, code, CycleModel(), res.cost)
    assert [sum(d.values()) for d in att["inside"]] == [int(c) for c in res.cost]
    with pytest.raises(ProfileError, match="the firmware reported"):
        prof_mod.attribute(blocks, chunks, prof_mod.CodeMap(twin, elf), CycleModel(), res.cost + 1)


def test_a_twin_with_other_code_is_refused(exact_profile, lstm_profile):
    _, exact_elf = exact_profile
    with pytest.raises(ProfileError, match="same loadable image"):
        prof_mod.debug_twin(exact_elf, lstm_profile[0]["gen_dir"])


def test_law_statements_split_by_data_flow(exact_gen):
    """The solves hold their pivots' square roots (6 of the 6x6 solve, 4 of the "ls" fit's 4x4) and no
    atan2 or tanh; the law keeps the 6 row-norm roots, the 4 |v_pair| and 4 w roots, the 6 tanh (the
    inline table kernel) and the 4 atan2."""
    src = exact_gen / "tilt_smc_law.c"
    parts = prof_mod.law_statement_parts(src)
    lines = src.read_text().splitlines()

    def count(fn, part):
        return sum(1 for ln, p in parts.items() if p == part and fn + "(" in lines[ln - 1])

    assert count("tilt_sqrtf", "cholesky solve") == 6 + 4
    assert count("tilt_sqrtf", "smc law") == 6 + 8
    assert count("tilt_atan2f", "smc law") == 4 and count("tilt_tanhf_table_inline", "smc law") == 6
    assert count("tilt_atan2f", "cholesky solve") == 0 and count("tilt_tanhf_table_inline", "cholesky solve") == 0


def test_net_lines_split_by_op(lstm_gen):
    src = lstm_gen / "tilt_nn_pdp_g.c"
    parts = prof_mod.net_line_parts(src)
    lines = src.read_text().splitlines()
    acts = [parts[i + 1] for i, l in enumerate(lines) if "tilt_sigmoidf(" in l or "tilt_tanhf(" in l]
    macs = [parts[i + 1] for i, l in enumerate(lines) if "* xk;" in l]
    assert acts and set(acts) == {"activations"}
    assert macs and set(macs) == {"dense"}


def _block(*insns):
    return Block([(0x1000 + 2 * i, 2, m, o) for i, (m, o) in enumerate(insns)])


def test_cycle_model_uses_the_trm_table():
    m = CycleModel()
    cyc, cls = m.block_cycles(_block(("vdiv.f32", "s0, s1, s2"), ("vsqrt.f32", "s3, s4"),
                                     ("vldmia", "r0!, {s8, s9, s10, s11}"), ("vfma.f32", "s5, s6, s7"),
                                     ("ldr", "r1, [r2]"), ("ldr", "r3, [r4, #4]"), ("str", "r5, [r6]"),
                                     ("push", "{r4, r5, r6, lr}"), ("vmovmi", "s0, s1"), ("sdiv", "r0, r1, r2"),
                                     ("vmov", "r0, s1"), ("vmov", "s2, s3, r1, r2")))
    assert cyc == [14, 14, 5, 3, 2, 1, 1, 5, 1, 12, 2, 2]
    assert cls[8] == "fp_move" and cls[10] == cls[11] == "fp_move_two"   # any core register: 2 (TRM)
    # a result used by the next instruction costs one more cycle (TRM 7.2.3)
    dep, _ = m.block_cycles(_block(("vadd.f32", "s0, s1, s2"), ("vmul.f32", "s3, s0, s4")))
    indep, _ = m.block_cycles(_block(("vadd.f32", "s0, s1, s2"), ("vmul.f32", "s3, s5, s4")))
    assert dep == [2, 1] and indep == [1, 1]
    assert m.taken_penalty("branch") == m.taken_penalty("call") == 2 and m.taken_penalty("alu") == 0
    assert m.doc["classes"]["fp_div_sqrt"]["cycles"] == 14 and "Technical Reference Manual" in m.doc["source"]


def test_cycle_estimate_is_labelled_and_plausible(exact_profile):
    prof, _ = exact_profile
    assert "ESTIMATE" in prof["unit"]
    # every instruction costs at least one cycle, and no class costs more than 14
    assert prof["total"] <= prof["step_cycles_estimate"] <= 14 * prof["total"]
    assert prof["unclassified_mnemonics"] == {}


def test_stacked_bar_plot(exact_profile, lstm_profile, tmp_path):
    out = prof_mod.plot_profile({"exact": exact_profile[0], "LSTM (random nets)": lstm_profile[0]},
                                tmp_path / "p.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_costs_of_the_exec_log_match_a_plain_run(exact_profile):
    """Logging does not change what is measured: the same flight without the log reports the same
    per-step costs (instruction counts are deterministic under -icount)."""
    from hil.lockstep import run_lockstep
    from hil.plant_link import PlantLink, traj_dict
    from hil.transports import QemuTransport
    from tiltctl.vehicle.trajectory import maneuver
    prof, elf = exact_profile
    traj = maneuver(5)
    with QemuTransport(elf, icount=prof_mod.QEMU_ICOUNT) as t:
        res = run_lockstep(t, traj_dict(traj), 1e-3, N_STEPS, PlantLink(traj), np.zeros(6, np.float32),
                           np.zeros(6, np.float32))
    assert [int(c) for c in res.cost] == prof["step_costs"]


def test_budget_cli_profile_json_and_plot(exact_gen, tmp_path, capsys):
    """`tiltctl budget --profile --json`: the profile beside the budget, its parts summing to its total
    (the median profiled step) in instructions and in estimated cycles, the per-step estimates the cycle
    row checks, the stacked plots in both units; --profile-steps 0 is bad input."""
    from tiltctl.app import cli
    argv = ["budget", "--gen", str(exact_gen), "--maneuver", "1", "--duration", "0.2", "--no-progress"]
    code = cli.main(argv + ["--profile", "--profile-steps", "20", "--plot", str(tmp_path / "c.png"), "--json"])
    r = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert code == 0 and r["ok"] and r["profile"]["steps_profiled"] == 20
    p = r["profile"]
    assert sum(p["parts"].values()) == p["total"]
    assert set(p["cycles_estimate_parts"]) <= set(p["parts"])
    assert sum(p["cycles_estimate_parts"].values()) == pytest.approx(p["step_cycles_estimate"], abs=0.1 * len(p["parts"]))
    assert p["total"] <= r["step_instructions_max"] and r["step_cycles_estimate"] > p["total"]
    assert r["step_cycles_estimate_max"] >= max(p["step_cycles"]) >= p["step_cycles_estimate"]
    assert p["step_costs"] == [int(c) for c in p["step_costs"]] and len(p["step_cycles"]) == 20
    for f in ("c-profile.png", "c-profile-cycles.png"):
        assert (tmp_path / f).stat().st_size > 10_000
    assert cli.main(argv + ["--profile", "--profile-steps", "0"]) == 2


def test_m7_profile_in_cycles_by_part(exact_gen, tmp_path, capsys):
    """The M7 build profiled on QEMU mps2-an500: its parts (instructions and estimated cycles, the M4's
    table as an upper bound: the note says so), its own count checked against its firmware's (profile()
    raises otherwise), the period at the M7's clock; the cycle plot of m4f and m7 side by side."""
    from tiltctl.app import cli
    argv = ["budget", "--gen", str(exact_gen), "--maneuver", "1", "--duration", "0.2", "--no-progress",
            "--profile", "--profile-steps", "10", "--json"]
    got = {}
    for target in ("m4f", "m7"):
        assert cli.main(argv + ["--target", target]) == 0
        got[target] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    m4, m7 = got["m4f"]["profile"], got["m7"]["profile"]
    assert (m4["target"], m7["target"]) == ("m4f", "m7") and m7["cycles_per_period"] == 216000
    assert "upper bound" in m7["cycles_note"] and "upper bound" not in m4["cycles_note"]
    assert got["m7"]["step_cycles_estimate_limit"] == 108000 and got["m7"]["failed"] == []
    assert sum(m7["parts"].values()) == m7["total"] and m7["cycles_estimate_parts"]["smc law"] > 0
    out = prof_mod.plot_profile({"exact m4f": m4, "exact m7": m7}, tmp_path / "cyc.png", unit="cycles")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
    with pytest.raises(ValueError):
        prof_mod.plot_profile({"m7": m7}, tmp_path / "x.png", unit="seconds")


def test_flash_reads_of_the_no_cache_bound():
    """Worst-case flash reads: literals and loads through a register 1 (LDRD 2, a block of N words the
    128-bit lines it can span), loads off the stack and stores 0; a fetch read where the next
    instruction starts another 128-bit line (the block's first is the caller's to add)."""
    from hil.cycles import flash_bound
    m = CycleModel()
    blk = _block(("ldr", "r0, [pc, #8]"), ("ldr", "r1, [sp, #4]"), ("ldr", "r2, [r3]"), ("ldrd", "r4, r5, [r6]"),
                 ("vldmia", "r0!, {s0, s1, s2, s3, s4, s5, s6, s7}"), ("pop", "{r4, pc}"), ("vpop", "{s16, s17}"),
                 ("str", "r0, [r1]"), ("vldr", "s0, [r2, #4]"), ("ldm", "sp!, {r0, r1}"))
    data, fetch = m.flash_reads(blk)
    assert data == [1, 0, 1, 2, 3, 0, 0, 0, 1, 0]
    assert fetch == [0, 0, 0, 0, 0, 0, 0, 0, 1, 0]              # 0x1010 starts the second line
    b = flash_bound([100.0, 120.0], [3, 1], [10, 10], 5)
    assert (b["max"], b["step"], b["data_reads"], b["fetch_reads"]) == (175.0, 1, 1, 10)   # 120 + 5 x 11


def test_the_no_cache_bound_of_a_profiled_step(exact_profile):
    prof, _ = exact_profile
    d, f, c = prof["step_flash_data_reads"], prof["step_flash_fetch_reads"], prof["step_cycles"]
    assert len(d) == len(f) == len(c) == N_STEPS
    assert all(0 < fi < ci for fi, ci in zip(f, prof["step_costs"])) and all(di > 0 for di in d)
    fb = prof["flash_bound"]
    assert fb["wait_states"] == 5 and fb["max"] == pytest.approx(max(ci + 5 * (di + fi) for ci, di, fi in zip(c, d, f)),
                                                                 abs=0.1)
