"""Per-part cost of the M4F control step, from the instructions QEMU executed, with a cycle estimate.

    from hil.profile import profile, plot_profile
    prof = profile(elf, gen_dir, n_steps=300)     # {"total": N, "parts": {"pdp_g dense": n, ...}, ...}
    plot_profile({"LSTM PDP": prof}, "profile.png")
    python -m hil.profile build/fw/<key>/m4f/tiltfw.elf --gen build/gen/pdp-lstm --json --plot p.png

How: the measured ELF runs the lockstep flight under ``-icount`` exactly as ``tiltctl budget`` runs it,
with ``-d in_asm,exec,nochain``: QEMU logs every translated block (its instructions) and every
executed block, and, since blocks are not chained, every execution is a log line. A block that ends
early is logged too ("cpu_io_recompile: rewound execution of TB to X": the instructions before the
MMIO access X ran; "Stopped execution of TB chain before": none ran), so the executed-instruction
sequence is exact. Stock Debian QEMU 7.2 loads TCG plugins but ships no plugin header, so a plugin
would need the header from QEMU's sources; the log needs nothing, costs about 0.5 MB and a few
milliseconds per step, and its count is checked against the firmware's own: for every profiled step
the instructions from the SysTick read in tilt_board_cycles to the one in tilt_board_cost (both
included) must equal the cost the step reported, or ProfileError is raised.

Which part an instruction belongs to comes from the DWARF line table and inline chain
(arm-none-eabi-addr2line -i) of a twin of the ELF built with ``-g``: -g changes no code, and the twin's
loadable image is compared byte for byte with the measured ELF's before it is used, so the profile is
of the very image that was measured. Parts inside the measured step (they add up to its count):
  * ``<net> dense`` / ``<net> activations`` / ``<net> other``: lines of tilt_nn_<net>.c after each
    op's ``/* node ... */`` comment ("W x" ops are dense; LSTM cells, Tanh, Sigmoid, Relu are
    activations; scaling and copies are other); tilt_tanhf/tilt_sigmoidf (and their _table
    variants) called from a net are its activations wherever the call sits, and so are their inline
    forms (tilt_*_table*_inline, the fast kernel's) by the inline chain; the fast kernel's folded
    output scaling counts for its dense layer;
  * ``cholesky solve`` / ``smc law``: the statements of tilt_smc_law.c's CasADi kernel, split by data
    flow (law_statement_parts: G G^T, the factorisation and both triangular solves are the solve;
    row scaling, s, w, v = G^T y, atan2 and the roots are the law);
  * ``model (a, G)`` (the exact-model controller), ``model glue`` (tilt_ctl_model.c: the nets'
    inputs, the G transposition, the finiteness check), ``trajectory`` (tilt_traj.c), ``controller
    glue`` (firmware_c/tilt_ctl.c: the status rules, validation, copies) and ``measurement`` (the
    SysTick reads themselves);
  * tilt_math functions, memcpy and the like count for the part that called them (a shadow call
    stack follows bl/blx and the returns to their return addresses).
The rest of each lockstep iteration (outside the measured step: the MAVLink parse of TILT_STEP_IN,
the pack of TILT_STEP_OUT, the UART driver, the loop) is reported apart under ``link``.

Cycles: each executed instruction is priced from the Cortex-M4 TRM tables in cortex_m4_timings.json
(with its stated assumptions: flash wait states hidden by the ART accelerator, refill P, load
pipelining, FPU result stalls); always an estimate, never a measurement. Every board (``target``: m4f,
m7, f405, its QEMU build and machine; the m7 priced with the M4's table, hil/cycles.py). Per step also
the flash reads it may make (``step_flash_fetch_reads``/``_data_reads``, hil.cycles.CycleModel.flash_reads)
and, with the budget's ``flash_wait_states``, ``flash_bound``: the no-cache upper bound.
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

from hil.cycles import TIMINGS, CycleModel  # noqa: F401 - TIMINGS re-exported for the callers
from hil.source_parts import ProfileError, law_statement_parts, net_line_parts  # noqa: F401 - ProfileError: the callers'
from hil.transports import QEMU_ICOUNT  # the measured runs' setting

HERE = Path(__file__).resolve().parent
ADDR2LINE = "arm-none-eabi-addr2line"
OBJCOPY = "arm-none-eabi-objcopy"
NM = "arm-none-eabi-nm"

STEP_PARTS_ORDER = ("dense", "activations", "other")
FIXED_PARTS = ("model (a, G)", "model glue", "smc law", "cholesky solve", "trajectory", "controller glue",
               "measurement")
LINK_PARTS = ("mavlink parse", "mavlink pack", "uart", "firmware loop")
ACTIVATION_FUNCS = re.compile(r"tilt_(?:sigmoid|tanh)f\w*")   # today's kernels and the table ones


def _require(tool: str) -> None:
    if shutil.which(tool) is None:
        raise ProfileError(f"{tool} not found on PATH (it is needed to profile the M4F firmware)")


# ---- the -g twin ----------------------------------------------------------------------------------

def loadable_image(elf: Path) -> bytes:
    _require(OBJCOPY)
    with tempfile.TemporaryDirectory(prefix="tilt-img-") as tmp:
        out = Path(tmp) / "img.bin"
        subprocess.run([OBJCOPY, "-O", "binary", str(elf), str(out)], check=True, capture_output=True)
        return out.read_bytes()


def debug_twin(elf: Path, gen_dir: Path, m4f_extra: str = "", build: str = "m4f") -> Path:
    """The firmware of ``gen_dir`` built again with -g (in its own build tree; ``build`` the firmware
    target, a board's qemu_build); refuses a twin whose loadable image differs from ``elf`` by one byte."""
    from hil.build import build_dir_for, build_firmware
    bdir = Path(str(build_dir_for(gen_dir)) + "-g")
    twin = build_firmware(build, gen_dir, build_dir=bdir, make_vars={"M4F_EXTRA": f"{m4f_extra} -g".strip()})
    if loadable_image(twin) != loadable_image(elf):
        raise ProfileError(f"{twin} (-g) does not have the same loadable image as {elf}: was {elf} built "
                           f"from {gen_dir} with M4F_EXTRA={m4f_extra!r}?")
    return twin


# ---- the QEMU execution log -----------------------------------------------------------------------

class Block:
    """One translated block: its instructions' addresses, sizes, mnemonics and operands."""
    __slots__ = ("pcs", "sizes", "mnems", "ops")

    def __init__(self, insns):
        self.pcs = [a for a, _, _, _ in insns]
        self.sizes = [s for _, s, _, _ in insns]
        self.mnems = [m for _, _, m, _ in insns]
        self.ops = [o for _, _, _, o in insns]


_INSN = re.compile(r"^0x([0-9a-f]+):\s+((?:[0-9a-f]{4} ?)+)\s+(\S+)\s*(.*)$")
_TRACE = re.compile(r"^Trace \d+: (0x[0-9a-f]+) \[[0-9a-f]+/([0-9a-f]+)/")


def read_exec_log(path: Path) -> tuple[list[Block], list[tuple[int, int]]]:
    """(blocks, chunks): chunks[i] = (block index, instructions of it that ran), in execution order."""
    blocks: list[Block] = []
    by_host: dict[str, int] = {}
    chunks: list[tuple[int, int]] = []
    pending: list | None = None
    cur: int | None = None

    def finish(n: int | None = None) -> None:
        nonlocal cur
        if cur is not None:
            k = len(blocks[cur].pcs) if n is None else n
            if k:
                chunks.append((cur, k))
        cur = None

    with open(path, errors="replace") as f:
        for line in f:
            head = line[:2]
            if head == "0x":
                if pending is not None:
                    m = _INSN.match(line.rstrip("\n"))
                    if m is None:
                        raise ProfileError(f"unreadable instruction line in {path}: {line!r}")
                    nbytes = len(m.group(2).replace(" ", "")) // 2
                    pending.append((int(m.group(1), 16), nbytes, m.group(3), m.group(4).strip()))
            elif head == "Tr":
                finish()
                m = _TRACE.match(line)
                if m is None:
                    raise ProfileError(f"unreadable trace line in {path}: {line!r}")
                host, pc = m.group(1), int(m.group(2), 16)
                if pending is not None:       # a block is translated right before its first run
                    blocks.append(Block(pending))
                    by_host[host] = len(blocks) - 1
                    pending = None
                if host not in by_host:
                    raise ProfileError(f"executed block {host} at {pc:#x} was never translated in the log")
                cur = by_host[host]
                if blocks[cur].pcs[0] != pc:
                    raise ProfileError(f"block {host} starts at {blocks[cur].pcs[0]:#x}, logged at {pc:#x}")
            elif line.startswith("cpu_io_recompile: rewound"):
                if cur is None:
                    raise ProfileError(f"I/O rewind without a running block: {line!r}")
                addr = int(line.rsplit(" ", 1)[1], 16)
                finish(blocks[cur].pcs.index(addr))   # the MMIO access itself runs in the next block
            elif line.startswith("Stopped execution of TB chain"):
                cur = None                            # the block did not start (icount budget)
            elif head == "IN":
                finish()
                pending = []
            elif head == "--":
                finish()
    finish()
    return blocks, chunks


# Functions that run at boot only, never in a lockstep iteration: the STM32F405's clock set-up polls
# RCC, which QEMU does not model, to its bound (2 x 200,000 polls, about 2.4 M instructions, 95 % of a
# 5-step trace). They are left out of the log (QEMU -dfilter), which changes nothing of any step.
BOOT_ONLY = ("tilt_f405_clock_init", "wait_set")


def elf_functions(elf: Path) -> list[tuple[int, int, str]]:
    """(address, size, name) of every function symbol of ``elf``, by address."""
    _require(NM)
    out = subprocess.run([NM, "-n", "-S", "--defined-only", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    return [(int(f[0], 16), int(f[1], 16), f[3]) for f in map(str.split, out.splitlines())
            if len(f) == 4 and f[2] in "tTwW"]


def _boot_filter(elf: Path) -> list[str]:
    """QEMU ``-dfilter`` arguments that log every address except the BOOT_ONLY functions of ``elf``
    (none: no arguments)."""
    skip = [(a, a + size) for a, size, name in elf_functions(elf) if name in BOOT_ONLY]
    if not skip:
        return []
    ranges, lo = [], 0
    for a, b in skip:
        if a > lo:
            ranges.append(f"{lo:#x}..{a - 1:#x}")
        lo = max(lo, b)
    ranges.append(f"{lo:#x}..0xffffffff")
    return ["-dfilter", ",".join(ranges)]


def traced_flight(elf: Path, log_path: Path, n_steps: int, traj=None, challenges=None, seed: int = 1,
                  machine: str = "mps2-an386", cpu: str = "cortex-m4"):
    """The lockstep flight of ``tiltctl budget`` (maneuver 5 unless ``traj``), n_steps steps, under
    -icount with the execution log on, on QEMU ``machine``/``cpu`` (a board of hil/boards.py).
    Returns the LockstepResult (per-step costs in .cost)."""
    from tiltctl.vehicle.plant import Challenges
    from tiltctl.vehicle.trajectory import maneuver
    from hil.lockstep import run_lockstep
    from hil.plant_link import PlantLink, traj_dict
    from hil.transports import QemuTransport
    traj = traj or maneuver(5)
    plant = PlantLink(traj, challenges or Challenges(), seed, 1e-3)
    extra = ["-d", "in_asm,exec,nochain", "-D", str(log_path), *_boot_filter(Path(elf))]
    with QemuTransport(Path(elf), icount=QEMU_ICOUNT, extra=extra, machine=machine, cpu=cpu) as t:
        return run_lockstep(t, traj_dict(traj), 1e-3, n_steps, plant, np.zeros(6, np.float32),
                            np.zeros(6, np.float32), step_timeout=5.0, shutdown=True)


# ---- code map: address -> part ----------------------------------------------------------------------

_PACK_NAMES = ("_pack", "finalize_message", "to_send_buffer", "send_msg", "send_step_out", "send_heartbeat",
               "tilt_fw_send_status", "mavlink_sha256")
_PARSE_NAMES = ("frame_char", "parse_char", "_decode", "_get_", "tilt_fw_rx_byte", "handle_")
_UART_NAMES = ("tilt_uart_write", "uart_putc", "tilt_board_read", "uart_init")
_NEUTRAL_NAMES = ("crc_", "mavlink_start_checksum", "mavlink_update_checksum", "_mav_", "mav_array_memcpy",
                  "mavlink_get_channel", "mavlink_get_msg_entry", "tilt_float_to_bits", "tilt_bits_to_float")


def _link_part(chain) -> str:
    for func, _, _ in chain:
        if any(k in func for k in _NEUTRAL_NAMES):
            continue
        if any(k in func for k in _UART_NAMES):
            return "uart"
        if any(k in func for k in _PACK_NAMES):
            return "mavlink pack"
        if any(k in func for k in _PARSE_NAMES):
            return "mavlink parse"
    return "firmware loop"


# tilt_math.h's inline kernels (and their row evaluators): activations wherever a net inlines them
_INLINE_ACTIVATIONS = ("tilt_tanhf_table_inline", "tilt_sigmoidf_table_inline", "tilt_tanhf_table32_inline",
                       "tilt_tanhf_table32x32_inline", "tilt_sigmoidf_table16_inline", "tilt_tanh_cubic_",
                       "tilt_tanh32_cubic_", "tilt_sigmoid_cubic_")


class CodeMap:
    """Function symbols of the ELF and the part of every address of interest (None: a helper whose
    instructions count for its caller's part)."""

    def __init__(self, twin: Path, elf: Path):
        _require(ADDR2LINE)
        self.twin = Path(twin)
        self.funcs: list[tuple[int, int, str]] = elf_functions(elf)
        self._starts = np.array([a for a, _, _ in self.funcs], dtype=np.int64)
        self._net_lines: dict[str, dict[int, str]] = {}
        self._law_lines: dict[str, dict[int, str]] = {}
        self.part: dict[int, str | None] = {}

    def function_at(self, pc: int) -> str | None:
        i = int(np.searchsorted(self._starts, pc, side="right")) - 1
        if i >= 0:
            a, size, name = self.funcs[i]
            if a <= pc < a + max(size, 1):
                return name
        return None

    def function_start(self, name: str) -> int:
        for a, _, n in self.funcs:
            if n == name:
                return a
        raise ProfileError(f"no function {name} in the ELF")

    def resolve(self, pcs) -> None:
        todo = sorted(set(int(p) for p in pcs) - set(self.part))
        for k in range(0, len(todo), 4000):
            batch = todo[k:k + 4000]
            out = subprocess.run([ADDR2LINE, "-e", str(self.twin), "-f", "-i", "-a", *[hex(p) for p in batch]],
                                 capture_output=True, text=True, check=True).stdout.splitlines()
            chains: dict[int, list] = {}
            cur = None
            i = 0
            while i < len(out):
                if out[i].startswith("0x"):
                    cur = int(out[i], 16)
                    chains[cur] = []
                    i += 1
                    continue
                func, loc = out[i], out[i + 1] if i + 1 < len(out) else "??:0"
                path, _, line = loc.split(" ")[0].rpartition(":")
                chains[cur].append((func, path, int(line) if line.isdigit() else 0))
                i += 2
            for pc in batch:
                self.part[pc] = self._classify(chains.get(pc, []), pc)

    def _classify(self, chain, pc: int) -> str | None:
        if any(func in ("tilt_board_cycles", "tilt_board_cost") for func, _, _ in chain):
            return "measurement"
        if any(func in _INLINE_ACTIVATIONS for func, _, _ in chain):     # tilt_math.h kernels inlined in a net
            for _, path, _ in chain:
                m = re.fullmatch(r"tilt_nn_(\w+)\.c", Path(path).name)
                if m:
                    return f"{m.group(1)} activations"
        for func, path, line in chain:
            name = Path(path).name
            m = re.fullmatch(r"tilt_nn_(\w+)\.c", name)
            if m:
                if path not in self._net_lines:
                    self._net_lines[path] = net_line_parts(Path(path))
                return f"{m.group(1)} {self._net_lines[path].get(line, 'other')}"
            if name == "tilt_smc_law.c":
                if path not in self._law_lines:
                    self._law_lines[path] = law_statement_parts(Path(path))
                if line in self._law_lines[path]:
                    return self._law_lines[path][line]
                return "smc law"
            if name.startswith("tilt_model_affine"):
                return "model (a, G)"
            if name == "tilt_traj.c":
                return "trajectory"
            if name == "tilt_ctl.c":
                return "controller glue"
            if name == "tilt_ctl_model.c":
                return "model glue"
            if name in ("tilt_fw.c", "board_mps2.c", "startup.c", "uart_mps2.c", "board_stm32f405.c",
                        "startup_stm32f405.c", "usart_stm32f405.c", "clock_stm32f405.c"):
                return _link_part(chain)
        if chain and not any(Path(p).name.startswith("tilt_math") for _, p, _ in chain):
            if any("mavlink" in p for _, p, _ in chain):
                return _link_part(chain)
        return None                               # tilt_math, newlib, libgcc: the caller's part


# ---- attribution ------------------------------------------------------------------------------------

def _markers(code: CodeMap, blocks: list[Block]) -> tuple[int, int]:
    """(start, end) addresses of the measured window: the last load in tilt_board_cycles (it reads
    SysTick's current value) and the first register-based load in tilt_board_cost that starts a
    block (the SysTick read: an MMIO access)."""
    def insns(fn):
        a = code.function_start(fn)
        seen = {}
        for b in blocks:
            for pc, m, o in zip(b.pcs, b.mnems, b.ops):
                if code.function_at(pc) == fn:
                    seen[pc] = (m, o)
        if not seen:
            raise ProfileError(f"{fn} (at {a:#x}) never ran: is this the lockstep firmware?")
        return sorted(seen.items())
    # the SysTick reads are MMIO: QEMU rewinds the block at each, so each starts a block of its own
    # (which also skips the f405's RAM read of its 'emulated' flag before them)
    starts = {b.pcs[0] for b in blocks}
    start = [pc for pc, (m, o) in insns("tilt_board_cycles") if m.startswith("ldr") and pc in starts]
    end = [pc for pc, (m, o) in insns("tilt_board_cost") if m.startswith("ldr") and "[pc" not in o
           and pc in starts]
    if not start or not end:
        raise ProfileError("could not find the SysTick reads in tilt_board_cycles/tilt_board_cost")
    return start[-1], end[0]


def attribute(blocks: list[Block], chunks: list[tuple[int, int]], code: CodeMap, cycles: CycleModel,
              costs) -> dict:
    """Per-step instructions and estimated cycles of each part, inside the measured window (checked
    against ``costs``) and outside it (the link)."""
    code.resolve([pc for b in blocks for pc in b.pcs])
    start_pc, end_pc = _markers(code, blocks)
    act_starts = {a: n for a, _, n in code.funcs if ACTIVATION_FUNCS.fullmatch(n)}
    cyc = [cycles.block_cycles(b) for b in blocks]
    reads = [cycles.flash_reads(b) for b in blocks]
    first_fetch: dict[int, int] = defaultdict(int)     # step -> line changes at its blocks' first instruction
    prev_line = None
    # tally[(step, in_window, context, block, first, end)] = [executions, taken branches at its end]
    tally: dict[tuple, list] = defaultdict(lambda: [0, 0])
    stack: list[list] = []           # [return address, part of the call site]
    step, in_win = -1, False
    pending_call = None
    calls: list[dict[str, int]] = []
    nch = len(chunks)
    for idx in range(nch):
        b, n = chunks[idx]
        blk = blocks[b]
        pc0 = blk.pcs[0]
        if pending_call is not None:             # the callee decides an activation's part
            site_part = pending_call
            if pc0 in act_starts and site_part and not site_part.startswith(FIXED_PARTS + LINK_PARTS):
                site_part = site_part.rsplit(" ", 1)[0] + " activations"
            stack[-1][1] = site_part
            pending_call = None
            if in_win:
                calls[step][code.function_at(pc0) or hex(pc0)] += 1
        while stack and stack[-1][0] == pc0:
            stack.pop()
        if pc0 == start_pc:
            step += 1
            in_win = True
            calls.append(defaultdict(int))
        ctx = stack[-1][1] if stack else "firmware loop"
        if in_win and prev_line is not None and pc0 >> 4 != prev_line:
            first_fetch[step] += 1
        prev_line = blk.pcs[n - 1] >> 4
        nxt = chunks[idx + 1][0] if idx + 1 < nch else None
        last = n - 1
        taken = int(nxt is not None and blocks[nxt].pcs[0] != blk.pcs[last] + blk.sizes[last])
        if step >= 0 and pc0 == end_pc and in_win and n > 1:   # the window ends after its first insn
            tally[(step, True, ctx, b, 0, 1)][0] += 1
            t = tally[(step, False, ctx, b, 1, n)]
        else:
            t = tally[(step, in_win, ctx, b, 0, n)]
        t[0] += 1
        t[1] += taken
        if pc0 == end_pc and in_win:
            in_win = False
        if blk.mnems[last] in ("bl", "blx"):
            site = blk.pcs[last]
            stack.append([site + blk.sizes[last], None])
            pending_call = code.part.get(site) or ctx
    n_steps = step + 1
    costs = np.asarray(costs, dtype=np.int64).reshape(-1)
    if n_steps != costs.size:
        raise ProfileError(f"the log holds {n_steps} measured steps, the flight reported {costs.size}")
    inside = [defaultdict(int) for _ in range(n_steps)]
    inside_cyc = [defaultdict(float) for _ in range(n_steps)]
    outside = [defaultdict(int) for _ in range(n_steps)]
    outside_cyc = [defaultdict(float) for _ in range(n_steps)]
    data_reads = np.zeros(n_steps, dtype=np.int64)
    fetch_reads = np.array([first_fetch.get(k, 0) for k in range(n_steps)], dtype=np.int64)
    for (s, win, ctx, b, lo, hi), (count, ntaken) in tally.items():
        if s < 0:
            continue
        blk = blocks[b]
        if win:
            data_reads[s] += count * sum(reads[b][0][lo:hi])
            fetch_reads[s] += count * sum(reads[b][1][lo:hi])     # [0] is 0: first_fetch has it
        ins, cy = (inside[s], inside_cyc[s]) if win else (outside[s], outside_cyc[s])
        c_list, classes = cyc[b]
        for i in range(lo, hi):
            part = code.part.get(blk.pcs[i]) or ctx or "firmware loop"
            if win and part in LINK_PARTS:
                part = "controller glue"
            ins[part] += count
            cy[part] += count * c_list[i]
            if i == hi - 1:
                cy[part] += ntaken * cycles.taken_penalty(classes[i])
    totals = np.array([sum(d.values()) for d in inside], dtype=np.int64)
    bad = np.nonzero(totals != costs)[0]
    if bad.size:
        k = int(bad[0])
        raise ProfileError(f"step {k}: the trace counts {int(totals[k])} instructions, the firmware "
                           f"reported {int(costs[k])} ({bad.size} steps differ)")
    return {"inside": inside, "inside_cycles": inside_cyc, "outside": outside, "outside_cycles": outside_cyc,
            "costs": costs, "markers": (start_pc, end_pc), "unclassified": dict(cycles.unclassified),
            "flash_data_reads": data_reads, "flash_fetch_reads": fetch_reads,
            "calls": calls}


def _ordered(parts: dict) -> dict:
    def key(p):
        if p in FIXED_PARTS:
            return (1, FIXED_PARTS.index(p), p)
        if p in LINK_PARTS:
            return (2, LINK_PARTS.index(p), p)
        net, _, kind = p.rpartition(" ")
        return (0, net, STEP_PARTS_ORDER.index(kind) if kind in STEP_PARTS_ORDER else 9)
    return {p: parts[p] for p in sorted(parts, key=key)}


def summarise(att: dict, clock_hz: float) -> dict:
    """The profile of the attributed steps (``clock_hz`` the board's: the time estimate's)."""
    costs = att["costs"]
    order = np.argsort(costs, kind="stable")
    med = int(order[(costs.size - 1) // 2])        # the lower median: an actual step
    mx = int(np.argmax(costs))

    def one(k):
        parts = _ordered({p: int(v) for p, v in att["inside"][k].items() if v})
        cyc = _ordered({p: round(v, 1) for p, v in att["inside_cycles"][k].items() if v})
        link = _ordered({p: int(v) for p, v in att["outside"][k].items() if v})
        return {"step": k, "total": int(costs[k]), "parts": parts, "cycles_estimate": round(sum(cyc.values()), 1),
                "calls": dict(sorted(att["calls"][k].items())),
                "cycles_estimate_parts": cyc,
                "link": {"total": int(sum(link.values())), "parts": link,
                         "cycles_estimate": round(sum(att["outside_cycles"][k].values()), 1),
                         "cycles_estimate_parts": _ordered({p: round(v, 1) for p, v in
                                                            att["outside_cycles"][k].items() if v})}}

    mean_parts: dict[str, float] = defaultdict(float)
    mean_cyc: dict[str, float] = defaultdict(float)
    for d, c in zip(att["inside"], att["inside_cycles"]):
        for p, v in d.items():
            mean_parts[p] += v / costs.size
        for p, v in c.items():
            mean_cyc[p] += v / costs.size
    step_cycles = np.array([sum(c.values()) for c in att["inside_cycles"]])
    m = one(med)
    return {"total": m["total"], "parts": m["parts"], "which": f"the median step (step {med} of the "
            f"{costs.size} profiled; lower median, an actual step)",
            "step_cycles_estimate": m["cycles_estimate"], "cycles_estimate_parts": m["cycles_estimate_parts"],
            "link": m["link"], "calls": m["calls"], "max_step": one(mx),
            "mean_over_steps": {"total": float(costs.mean()),
                                "parts": _ordered({p: round(v, 2) for p, v in mean_parts.items()}),
                                "cycles_estimate": float(step_cycles.mean()),
                                "cycles_estimate_parts": _ordered({p: round(v, 1) for p, v in mean_cyc.items()})},
            "steps_profiled": int(costs.size), "step_costs": [int(c) for c in costs],
            "step_instructions_max": int(costs.max()),
            "step_instructions_median": float(np.median(costs)),
            "step_cycles_estimate_max": float(step_cycles.max()),
            "step_cycles": [round(float(c), 1) for c in step_cycles],
            "step_flash_data_reads": [int(v) for v in att["flash_data_reads"]],
            "step_flash_fetch_reads": [int(v) for v in att["flash_fetch_reads"]],
            "step_time_estimate_us_max": float(step_cycles.max() / clock_hz * 1e6),
            "unit": "instructions (QEMU -icount, exact); cycles are an ESTIMATE from the Cortex-M4 TRM "
                    "(hil/cortex_m4_timings.json), not a measurement",
            "clock_hz": clock_hz,
            "unclassified_mnemonics": att["unclassified"]}


def profile(elf, gen_dir, n_steps: int = 300, *, traj=None, challenges=None, seed: int = 1,
            work_dir=None, m4f_extra: str = "", timings: Path | None = None, keep_log: bool = False,
            target: str = "m4f") -> dict:
    """Profile ``n_steps`` lockstep steps of the measured ``elf`` (firmware of ``gen_dir`` for the
    board ``target``: m4f, m7, f405, its QEMU build, hil/boards.py); see the module docstring.
    ``timings`` defaults to the board's (hil.cycles.timings_for). Returns {"total", "parts",
    "step_cycles_estimate", "step_cycles", "link", "max_step", ...}."""
    from hil.boards import BOARDS
    from hil.budget import load_budget
    from hil.cycles import timings_for
    for tool in ("qemu-system-arm", OBJCOPY, NM, ADDR2LINE):
        _require(tool)
    if target not in BOARDS:
        raise ProfileError(f"no board {target!r}: one of {sorted(BOARDS)}")
    board = BOARDS[target]
    default_timings, note = timings_for(target)
    timings = Path(timings) if timings else default_timings
    elf, gen_dir = Path(elf), Path(gen_dir)
    twin = debug_twin(elf, gen_dir, m4f_extra, build=board.qemu_build)
    model = CycleModel(timings)
    with tempfile.TemporaryDirectory(prefix="tilt-profile-", dir=work_dir) as tmp:
        log = Path(tmp) / "exec.log"
        res = traced_flight(elf, log, n_steps, traj, challenges, seed, machine=board.machine, cpu=board.cpu)
        if keep_log:
            np.save(Path(work_dir or ".") / "exec.cost.npy", res.cost)
        blocks, chunks = read_exec_log(log)
        log_bytes = log.stat().st_size
        if keep_log:
            shutil.copy(log, Path(work_dir or ".") / "exec.log")
    code = CodeMap(twin, elf)
    att = attribute(blocks, chunks, code, model, res.cost)
    bud = load_budget(board.budget)
    clock_hz = float(bud["clock_hz"])
    out = summarise(att, clock_hz)
    out["cycles_per_period"] = int(round(bud["clock_hz"] / bud["loop_hz"]))
    if "flash_wait_states" in bud:
        from hil.cycles import flash_bound
        out["flash_bound"] = flash_bound(out["step_cycles"], out["step_flash_data_reads"],
                                         out["step_flash_fetch_reads"], bud["flash_wait_states"])
    out.update({"elf": str(elf), "debug_twin": str(twin), "gen_dir": str(gen_dir), "log_bytes": log_bytes,
                "target": target, "timings": str(timings), "cycles_note": note,
                "budget_clock_hz": clock_hz,
                "method": "QEMU 7.2 -d in_asm,exec,nochain under -icount " + QEMU_ICOUNT +
                          "; addresses mapped with the DWARF line table of a -g twin (same image)",
                "cycle_assumptions": {k: v.get("value") for k, v in model.doc["assumptions"].items()}})
    return out


def budget_profile(gen_dir, n_steps: int = 300, *, traj=None, challenges=None, seed: int = 1,
                   work_dir=None, target: str = "m4f") -> dict:
    """The profile as ``tiltctl budget --profile --json`` reports it: the firmware of the controller
    folder ``gen_dir`` for the board ``target`` (its QEMU build, hil.build), ``n_steps`` lockstep steps
    profiled, and {"total": N, "parts": {part: instructions}, "which", "step_cycles_estimate",
    "cycles_estimate_parts", "step_cycles", "link", "steps_profiled", "unit", ...}: total and parts are
    the median profiled step's (an actual step; "which" says which), the parts add up to the total
    (checked here, besides the check of each step's count against the firmware's own in attribute()),
    the cycles an estimate (hil/cycles.py), "step_cycles" every profiled step's, in flight order."""
    from hil.boards import BOARDS
    from hil.build import build_firmware
    gen_dir = Path(gen_dir)
    if target not in BOARDS:
        raise ProfileError(f"no board {target!r}: one of {sorted(BOARDS)}")
    prof = profile(build_firmware(BOARDS[target].qemu_build, gen_dir), gen_dir, n_steps, traj=traj,
                   challenges=challenges, seed=seed, work_dir=work_dir, target=target)
    if sum(prof["parts"].values()) != prof["total"]:       # pragma: no cover - attribute() checks each step
        raise ProfileError(f"the parts add up to {sum(prof['parts'].values())}, the step to {prof['total']}")
    keys = ("total", "parts", "which", "step_cycles_estimate", "cycles_estimate_parts", "link", "steps_profiled",
            "step_instructions_max", "step_instructions_median", "step_cycles_estimate_max", "step_cycles",
            "step_costs", "unit", "target", "timings", "cycles_note", "clock_hz", "cycles_per_period",
            "step_flash_data_reads", "step_flash_fetch_reads")
    return {**{k: prof[k] for k in keys}, "flash_bound": prof.get("flash_bound")}


# ---- plot -------------------------------------------------------------------------------------------

def plot_profile(profiles: dict[str, dict], path, title: str | None = None, with_link: bool = False,
                 unit: str = "instructions"):
    """Stacked bars: one bar per profile (label -> profile()), one colour per part, in ``unit``:
    "instructions" (QEMU -icount, exact) or "cycles" (the estimate of each part, hil/cycles.py; each
    bar labelled with its share of its board's control period when the profile knows the period)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if unit not in ("instructions", "cycles"):
        raise ValueError(f"unit: instructions or cycles, not {unit!r}")
    key = "parts" if unit == "instructions" else "cycles_estimate_parts"

    def vals_of(prof):
        v = dict(prof[key])
        if with_link:
            for p, n in prof["link"].get(key, {}).items():
                v[p] = v.get(p, 0) + n
        return v

    parts: list[str] = []
    for prof in profiles.values():
        parts += [p for p in vals_of(prof) if p not in parts]
    parts = list(_ordered({p: 0 for p in parts}))
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(profiles), 5.5))
    cmap = plt.get_cmap("tab20")
    labels = list(profiles)
    per = {l: vals_of(profiles[l]) for l in labels}
    bottom = np.zeros(len(labels))
    for i, part in enumerate(parts):
        vals = np.array([per[l].get(part, 0) for l in labels], float)
        ax.bar(labels, vals, bottom=bottom, color=cmap(i % 20), label=part, width=0.6)
        bottom += vals
    for x, l in enumerate(labels):
        p = profiles[l]
        if unit == "instructions":
            text = f"{p['total']:,}\n~{p['step_cycles_estimate']:,.0f} cyc (est.)"
        else:
            text = f"~{p['step_cycles_estimate']:,.0f} cyc (est.)\n{p['total']:,} instr"
            if p.get("cycles_per_period"):
                text += f"\n{100 * p['step_cycles_estimate'] / p['cycles_per_period']:.1f} % of period"
        ax.text(x, bottom[x], text, ha="center", va="bottom", fontsize=8)
    ax.set_ylabel("instructions (QEMU -icount, exact)" if unit == "instructions" else
                  "cycles (ESTIMATE: Cortex-M4 TRM timings, hil/cycles.py)")
    if title is None:
        title = ("M4F instructions per step, by part" if unit == "instructions" else
                 "estimated cycles per step, by part")
    ax.set_title(title, fontsize=10)
    ax.set_ylim(0, bottom.max() * 1.25 if bottom.size else 1)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Per-part instruction profile (and cycle estimate) of the M4F step")
    ap.add_argument("elf", type=Path)
    ap.add_argument("--gen", type=Path, required=True, help="the controller folder the ELF was built from")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--plot", type=Path)
    ap.add_argument("--target", default="m4f", help="the board the ELF is built for: m4f, m7, f405 (its QEMU build)")
    ap.add_argument("--unit", choices=("instructions", "cycles"), default="instructions", help="the plot's unit")
    a = ap.parse_args(argv)
    prof = profile(a.elf, a.gen, a.steps, target=a.target)
    if a.plot:
        plot_profile({a.gen.name: prof}, a.plot, unit=a.unit)
    if a.json:
        print(json.dumps(prof))
    else:
        print(f"{prof['which']}: {prof['total']} instructions, ~{prof['step_cycles_estimate']:.0f} cycles (estimate)")
        for p, v in prof["parts"].items():
            cyc = prof["cycles_estimate_parts"].get(p, 0)
            print(f"  {p:28s} {v:8d}  {100 * v / prof['total']:5.1f} %   ~{cyc:8.0f} cycles (estimate)")
        print(f"  link (outside the measured step): {prof['link']['total']} instructions")
        for p, v in prof["link"]["parts"].items():
            print(f"    {p:26s} {v:8d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
