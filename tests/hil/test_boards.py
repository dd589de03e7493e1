"""The five levels agree bit for bit (SIL, host, m4f, m7, f405), the STM32F405's two images, the
M7's float32-only control path, and the budget of each board.

Real parts only: the exported exact-model controller and one with untrained LSTM PDP nets, built with
gcc and arm-none-eabi-gcc, flown under qemu-system-arm -icount (mps2-an386, mps2-an500,
netduinoplus2) against the Python plant; a missing tool fails the test.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.boards import BOARDS
from hil.build import build_firmware
from hil.plant_link import PlantLink, traj_dict
from hil.targets import run_target
from levels import assert_all_agree, fly_every_level, require_tools
from tiltctl.app import cli
from tiltctl.vehicle.plant import Challenges
from tiltctl.vehicle.trajectory import maneuver

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "codegen"))
from random_nets import make_net  # noqa: E402  (tests/codegen: untrained PDP nets)

DT = 1e-3


@pytest.fixture(scope="module")
def tools():
    require_tools()


@pytest.fixture(scope="module")
def exact_gen(tools):
    from shared_gen import exact_gen
    return exact_gen()


@pytest.fixture(scope="module")
def lstm_gen(tmp_path_factory, tools):
    from tiltctl.learning.modeldir import save_pdp
    model = save_pdp(tmp_path_factory.mktemp("boards_model") / "pdp-lstm", make_net("lstm", "a", 1),
                     make_net("lstm", "G", 2), arch="lstm")
    from shared_gen import exported
    return exported("lstm", model, measure=False)


def test_five_levels_agree_bit_for_bit_exact_controller(exact_gen):
    assert_all_agree(fly_every_level(exact_gen, 400), 400)


def test_five_levels_agree_bit_for_bit_lstm_controller(lstm_gen):
    assert_all_agree(fly_every_level(lstm_gen, 150), 150)


# ---- the STM32F405 images -----------------------------------------------------------------------------

def sections(elf: Path) -> dict[str, tuple[int, int]]:
    """Allocated sections of ``elf``: name -> (size, address)."""
    out = subprocess.run(["arm-none-eabi-objdump", "-h", str(elf)], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    found = {}
    for line, flags in zip(out, out[1:]):
        f = line.split()
        if len(f) >= 7 and f[0].isdigit() and "ALLOC" in flags:
            found[f[1]] = (int(f[2], 16), int(f[3], 16))
    return found


CCM = (0x10000000, 0x10000000 + (64 << 10))
SRAM_SILICON = (0x20000000, 0x20000000 + (128 << 10))
SRAM_QEMU = (0x20000000, 0x20000000 + (192 << 10))   # QEMU 7.2's netduinoplus2 maps 192 KiB, no CCM
FLASH = (0x08000000, 0x08000000 + (1 << 20))


def inside(sec: tuple[int, int], region: tuple[int, int]) -> bool:
    size, addr = sec
    return region[0] <= addr and addr + size <= region[1]


def test_f405_flash_and_qemu_images_same_sections_ccm_where_documented(exact_gen, tmp_path):
    flash_elf = build_firmware(BOARDS["f405"].flash_build, exact_gen)
    qemu_elf = build_firmware(BOARDS["f405"].qemu_build, exact_gen)
    fl, qe = sections(flash_elf), sections(qemu_elf)
    assert {k: v[0] for k, v in fl.items()} == {k: v[0] for k, v in qe.items()}, (fl, qe)
    assert {".isr_vector", ".text", ".stack", ".ccm_bss", ".bss"} <= set(fl)
    assert fl[".isr_vector"][1] == qe[".isr_vector"][1] == FLASH[0]
    for name in (".stack", ".ccm_bss"):
        assert inside(fl[name], CCM), (name, hex(fl[name][1]))
        assert inside(qe[name], SRAM_QEMU) and not inside(qe[name], SRAM_SILICON), (name, hex(qe[name][1]))
    assert fl[".stack"][1] == CCM[0]     # the stack at the bottom of the CCM: an overflow faults
    assert fl[".ccm_bss"][0] > 0, "no controller state in the CCM"
    for name in (".data", ".bss"):
        assert inside(fl[name], SRAM_SILICON) and fl[name] == qe[name], name
    for name in (".isr_vector", ".text"):
        assert inside(fl[name], FLASH) and fl[name] == qe[name], name
    # the images a user flashes: .bin is the flash content, .hex the same bytes
    binary = flash_elf.with_suffix(".bin").read_bytes()
    load_end = max(a + s for n, (s, a) in fl.items() if inside((s, a), FLASH))
    assert len(binary) == load_end - FLASH[0] + fl[".data"][0]
    subprocess.run(["arm-none-eabi-objcopy", "-I", "ihex", "-O", "binary", str(flash_elf.with_suffix(".hex")),
                    str(tmp_path / "from_hex.bin")], check=True)
    assert (tmp_path / "from_hex.bin").read_bytes() == binary
    assert binary[:4] == (CCM[0] + fl[".stack"][0]).to_bytes(4, "little"), "initial SP is not the CCM stack top"


def test_only_the_flashed_board_gets_flashable_images(exact_gen):
    """f405 gets .bin and .hex; the emulator-only builds only their .elf (a semihosting image faults
    on silicon, the QEMU link of the F405 has no CCM), an earlier build's images removed."""
    for build in ("f405", "f405-qemu", "f405-semihost", "m7-semihost"):
        elf = build_firmware(build, exact_gen)
        if build != "f405":                          # as a build before this rule left them
            for suffix in (".bin", ".hex"):
                elf.with_suffix(suffix).write_bytes(b"stale")
            elf = build_firmware(build, exact_gen)
        images = {p.suffix for p in elf.parent.glob("tiltfw.*")} & {".bin", ".hex"}
        assert images == ({".bin", ".hex"} if build == "f405" else set()), (build, images)


# ---- the M7: float32 only ------------------------------------------------------------------------------

def f64_instructions(elf: Path) -> list[str]:
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    lines = [ln for ln in dis.splitlines() if ln.count("\t") >= 2]
    assert lines, "no instructions disassembled"
    return [ln for ln in lines if ".f64" in ln.split("\t")[2] or "__aeabi_d" in ln]


def test_m7_image_has_no_double_precision_instruction(exact_gen, lstm_gen):
    """The M7's FPv5-D16 has a double unit: -mfpu=fpv5-d16 must not make the control path use it. The
    whole image is checked (the control path, the link, the board code)."""
    for gen in (exact_gen, lstm_gen):
        elf = build_firmware("m7", gen)
        attrs = subprocess.run(["arm-none-eabi-readelf", "-A", str(elf)], capture_output=True, text=True,
                               check=True).stdout
        assert "FPv5/FP-D16" in attrs, attrs
        assert not f64_instructions(elf), f64_instructions(elf)[:5]


# ---- budgets per board ---------------------------------------------------------------------------------

def budget_cli(argv, capsys):
    # 10 traced steps price the cycle row as 200 would (the rest at their exact counts x the highest CPI)
    code = cli.main(["budget", "--duration", "0.2", "--maneuver", "1", "--profile-steps", "10", "--json", *argv])
    out = capsys.readouterr().out.strip().splitlines()
    return code, (json.loads(out[-1]) if out else None)


@pytest.mark.parametrize("target", ["m4f", "m7", "f405"])
def test_budget_per_board_ok_then_exit_1_under_a_lowered_limit(exact_gen, target, capsys, tmp_path):
    code, r = budget_cli(["--target", target, "--gen", str(exact_gen)], capsys)
    board_file = BOARDS[target].budget
    assert (code, r["ok"], r["target"]) == (0, True, target), r["failed"]
    assert Path(r["budget_file"]) == board_file and r["part"] == json.loads(board_file.read_text())["part"]
    assert r["elf"].endswith(f"/{BOARDS[target].flash_build}/tiltfw.elf")
    tight = json.loads(board_file.read_text())
    tight["stack_bytes_max"] = r["stack_bytes"] - 1
    p = tmp_path / f"{target}.json"
    p.write_text(json.dumps(tight))
    code, r = budget_cli(["--target", target, "--gen", str(exact_gen), "--budget", str(p)], capsys)
    assert (code, r["ok"]) == (1, False) and r["failed"] == ["stack_bytes"], r["failed"]


def test_f405_budget_checks_ccm_and_sram_apart(exact_gen, tmp_path):
    from hil.budget import check_budget
    elf = build_firmware("f405", exact_gen)
    b = json.loads(BOARDS["f405"].budget.read_text())
    rep = check_budget(elf, BOARDS["f405"].budget)
    assert rep["ok"], rep["failed"]
    ccm = rep["regions"]["ccm"]
    b["regions"]["ccm"]["bytes_max"] = ccm - 1
    p = tmp_path / "f405_ccm.json"
    p.write_text(json.dumps(b))
    rep = check_budget(elf, p)
    assert not rep["ok"] and any("ccm" in f for f in rep["failed"]), rep["failed"]


# ---- exit statuses of the board targets ----------------------------------------------------------------

def hil_cli(argv, capsys, monkeypatch, firmware_gen=None):
    if firmware_gen is not None:
        monkeypatch.setenv(cli.TEST_FIRMWARE_GEN_ENV, str(firmware_gen))
    code = cli.main(["hil", "--maneuver", "1", "--duration", "0.1", "--json", "--no-progress", *argv])
    out, err = capsys.readouterr()
    lines = out.strip().splitlines()
    return code, (json.loads(lines[-1]) if code in (0, 1) and lines else None), err


@pytest.mark.parametrize("link", ["semihost", "uart"])
@pytest.mark.parametrize("target", ["m7", "f405"])
def test_board_exit_statuses(exact_gen, target, link, tmp_path, capsys, monkeypatch):
    """On each byte path (the default, semihost, and --link uart): 0 bit-exact, 1 a mismatch, 3 a
    firmware that traps, 2 a bad controller folder."""
    from test_verdicts import at_call, saturated_flipped, variant
    args = ["--target", target, "--gen", str(exact_gen)] + ([] if link == "semihost" else ["--link", link])
    code, r, _ = hil_cli(args, capsys, monkeypatch)
    assert (code, r["bit_exact"], r["target"], r["link"]) == (0, True, target, link)
    fw = variant(exact_gen, tmp_path / "sat", saturated_flipped)
    code, r, _ = hil_cli(args, capsys, monkeypatch, firmware_gen=fw)
    assert (code, r["bit_exact"], r["first_mismatch"]["field"]) == (1, False, "status")
    fw = variant(exact_gen, tmp_path / "trap", at_call(30, "__builtin_trap();"))
    code, r, err = hil_cli(args, capsys, monkeypatch, firmware_gen=fw)
    assert code == 3 and r is None and "the target failed" in err, err
    assert "TILT_STEP_OUT(step 28" in err, err
    code, _, err = hil_cli([*args[:2], "--gen", str(tmp_path / "missing"), *args[4:]], capsys, monkeypatch)
    assert code == 2, err


def test_report_budget_table_has_a_row_per_board(exact_gen):
    """tiltctl reproduce's budget table (report._budget_boards) from real budget reports of each board."""
    from tiltctl.app import hil_run, report
    budgets = {}
    for target in BOARDS:
        traj = maneuver(1)
        out = run_target(target, exact_gen, traj_dict(traj), DT, 100, lambda: PlantLink(traj, Challenges(), 1, DT),
                         np.zeros(6, np.float32), np.zeros(6, np.float32))
        budgets[target] = hil_run.budget_of_run(exact_gen, "exact", out["result"], out["bit_exact"],
                                                BOARDS[target].budget, target=target)
    md = report._budget_boards(budgets)
    rows = [ln for ln in md.splitlines() if ln.startswith("| ") and not ln.startswith("| board")]
    assert [r.split(" | ")[0][2:] for r in rows] == list(BOARDS), md
    for r, (target, b) in zip(rows, budgets.items()):
        assert b["part"] in r and f"| {b['flash_bytes']} |" in r and r.rstrip().endswith("| ok |"), r
    assert "ccm " in rows[list(BOARDS).index("f405")]
