"""Static checks of the firmware and a generated controller (tests/shared_gen.py's exact export):

* cppcheck --enable=warning,style,performance,portability --error-exitcode=1 over firmware_c/ (loop,
  math, boards, fuzz target) and the generated C, clean; every suppression is file-scoped and
  justified in firmware_c/cppcheck.supp;
* cppcheck's MISRA C:2012 addon, enforcing the rules that carry the firmware's guarantees
  (INVARIANTS.md 6): no recursion (17.2), no variable-length arrays (18.8), no heap (21.3), no
  stdio (21.6), no goto (15.1), no setjmp/signal/stdarg (21.4, 21.5, 17.1); the advisory rest is
  reported, not enforced;
* no banned identifiers (malloc, free, printf, ...) in firmware_c/ or the generated C (STYLE.md);
* the M4F budget (hil/budget.py against hil/budgets/m4f.json: flash, RAM, worst-case stack over the
  call graph, per-step instructions) with the real exact controller linked in.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
FW = REPO / "firmware_c"
SUPP = FW / "cppcheck.supp"
ENFORCED_MISRA = ("17.2", "18.8", "21.3", "21.6", "15.1", "21.4", "21.5", "17.1")
BANNED = re.compile(r"\b(malloc|calloc|realloc|free|printf|fprintf|sprintf|puts|alloca)\s*\(")


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.fail(f"{name} is required by this test and is not on PATH", pytrace=False)
    return path


def exact_gen_dir() -> Path:
    from shared_gen import exact_gen
    return exact_gen()


def _sources(gen: Path) -> list[Path]:
    return (sorted(FW.glob("*.c")) + sorted((FW / "boards").glob("*.c")) + sorted((FW / "boards").glob("*/*.c"))
            + sorted((FW / "fuzz").glob("*.c"))
            + sorted(gen.glob("*.c")))


def test_cppcheck_clean(tmp_path):
    _tool("cppcheck")
    gen = exact_gen_dir()
    cmd = ["cppcheck", "--enable=warning,style,performance,portability", "--error-exitcode=1", "--std=c99",
           "-q", f"--suppressions-list={SUPP}", "--template={file}:{line}: {severity} [{id}] {message}",
           f"-I{FW}", f"-I{gen}", f"-I{FW / 'boards' / 'mps2-an386'}",
           *(str(p.relative_to(REPO)) if p.is_relative_to(REPO) else str(p) for p in _sources(gen))]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=REPO)
    findings = [ln for ln in (proc.stdout + proc.stderr).splitlines() if re.search(r"\[\w+\]", ln)]
    assert proc.returncode == 0 and not findings, "\n".join(findings) or proc.stderr


def test_every_suppression_is_file_scoped_and_justified():
    lines = SUPP.read_text().splitlines()
    rules = [(i, ln) for i, ln in enumerate(lines) if ln.strip() and not ln.startswith("//")]
    assert rules
    for i, ln in rules:
        assert ":" in ln or ln == "missingIncludeSystem", f"global suppression: {ln}"
        j = i - 1
        while j >= 0 and lines[j].strip() and not lines[j].startswith("//"):
            j -= 1                        # a group of suppressions shares its comment
        assert j >= 0 and lines[j].startswith("//") and len(lines[j]) > 10, f"no justification for {ln}"
        if ":" in ln:
            assert (REPO / ln.split(":", 1)[1]).is_file(), f"suppression for a missing file: {ln}"


MISRA_CMD = ["cppcheck", "--addon=misra", "--std=c99", "-q", "--template={file}:{line}: [{id}]"]
MISRA_FINDING = re.compile(r"^(.*): \[misra-c2012-([0-9.]+)\]", re.M)
# A probe with one violation of each enforced rule: if the addon did not run (missing, broken, or
# reporting in another format), the probe's findings are missing.
MISRA_PROBE = """#include <stdlib.h>
#include <stdarg.h>
#include <stdio.h>
#include <setjmp.h>
#include <signal.h>
static int probe_rec(int n);
static int probe_rec(int n) { return (n > 0) ? probe_rec(n - 1) : 0; }
int probe_a(int n);
int probe_a(int n) { return probe_rec(n); }
void *probe_heap(void);
void *probe_heap(void) { void *p = malloc(4u); free(p); return NULL; }
int probe_va(int n, ...);
int probe_va(int n, ...) { va_list ap; va_start(ap, n); va_end(ap); return n; }
int probe_goto(int n);
int probe_goto(int n) { int r = n; if (r > 0) { goto done; } r = 2; done: return r; }
int probe_vla(int n);
int probe_vla(int n) { int buf[n]; buf[0] = 1; return buf[0]; }
void probe_io(void);
void probe_io(void) { (void)printf("x"); }
"""
MISRA_PROBE_RULES = set(ENFORCED_MISRA)


def test_misra_addon_reports_the_enforced_rules(tmp_path):
    """cppcheck's MISRA addon runs and reports, in the format the next test parses, the probe's
    violation of every enforced rule: so "no finding" in the next test means none, not "not run"."""
    _tool("cppcheck")
    probe = tmp_path / "probe.c"
    probe.write_text(MISRA_PROBE)
    proc = subprocess.run([*MISRA_CMD, str(probe)], capture_output=True, text=True, timeout=120)
    found = {rule for _, rule in MISRA_FINDING.findall(proc.stdout + proc.stderr)}
    assert MISRA_PROBE_RULES <= found, f"missing {sorted(MISRA_PROBE_RULES - found)}:\n{proc.stdout}{proc.stderr}"


def test_misra_rules_that_carry_the_invariants():
    _tool("cppcheck")
    gen = exact_gen_dir()
    srcs = [FW / "tilt_fw.c", FW / "tilt_math.c", FW / "tilt_traj.c", *sorted(gen.glob("*.c"))]
    # MAVLINK_MAX_PACKET_LEN comes from the generated mavlink headers, which are not analysed
    # (cppcheck would take minutes over their configurations); without it, buf[] looks like a VLA.
    cmd = [*MISRA_CMD, "-DMAVLINK_MAX_PACKET_LEN=280", f"-I{FW}", f"-I{gen}", *map(str, srcs)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=REPO)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-2000:]
    found = MISRA_FINDING.findall(out)
    enforced = [f"{where}: rule {rule}" for where, rule in found if rule in ENFORCED_MISRA]
    assert not enforced, "\n".join(enforced)
    advisory: dict[str, int] = {}
    for _, rule in found:
        advisory[rule] = advisory.get(rule, 0) + 1
    print("MISRA (reported, not enforced):", dict(sorted(advisory.items())))


def test_no_banned_identifiers():
    gen = exact_gen_dir()
    hits = []
    for p in sorted(FW.rglob("*.[ch]")) + sorted(gen.glob("*.[ch]")):
        if p.parent.name == "fuzz" or p.name == "board_host.c":
            continue        # the fuzz harness and the example's host board run on the host only
        for n, ln in enumerate(p.read_text().splitlines(), 1):
            code = re.sub(r"/\*.*?\*/|//.*$", "", ln)
            if BANNED.search(code) and not code.lstrip().startswith("*"):
                hits.append(f"{p.relative_to(REPO)}:{n}: {ln.strip()}")
    assert not hits, "\n".join(hits)


def test_m4f_budget_with_the_real_controller(tmp_path):
    """Flash, RAM, worst-case stack (call graph) and per-step instructions of the M4F firmware with
    the shared exact export (tests/shared_gen.py) linked in, against hil/budgets/m4f.json."""
    _tool("arm-none-eabi-gcc")
    _tool("arm-none-eabi-size")
    _tool("qemu-system-arm")
    from hil.budget import check_budget
    from hil.build import build_firmware
    from hil.lockstep import run_lockstep
    from hil.plant_link import PlantLink, traj_dict
    from hil.transports import QemuTransport
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.trajectory import maneuver
    gen = exact_gen_dir()
    elf = build_firmware("m4f", gen)
    traj = maneuver(1)
    with QemuTransport(elf, log_path=tmp_path / "q.log") as t:
        res = run_lockstep(t, traj_dict(traj), 1e-3, 200, PlantLink(traj, Challenges(), 1, 1e-3),
                           np.zeros(6, np.float32), np.zeros(6, np.float32), shutdown=True)
    rep = check_budget(elf, step_costs=res.cost)
    assert rep["ok"], rep["failed"]
    assert 0 < rep["stack_bytes"] <= 16384
    assert rep["stack"]["worst_path"][:2] == ["Reset_Handler", "main"]
    assert not rep["stack"].get("errors"), rep["stack"]["errors"]
    assert rep["step_instructions_max"] == int(res.cost.max()) > 0
    print("budget (exact controller):", {k: rep[k] for k in ("flash_bytes", "ram_bytes", "stack_bytes",
                                                             "step_instructions_max")})
