"""libFuzzer on the firmware's input path (firmware_c/fuzz/fuzz_link.c) with the real generated
exact controller linked in, under ASan and UBSan, for 60 s from the committed seed corpus.

Zero crashes, zero sanitizer reports, zero invariant breaches (the target aborts on one): the
exit status must be 0 and the output must carry none of the sanitizers' or libFuzzer's crash
markers. The longer run is documented in firmware_c/fuzz/README.md.
"""
from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent.parent
FUZZ = REPO / "firmware_c" / "fuzz"
SECONDS = 60
MARKERS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:", "UndefinedBehaviorSanitizer",
           "deadly signal", "SUMMARY:", "Test unit written", "==ERROR", "timeout after", "out-of-memory")


def load_builder():
    spec = importlib.util.spec_from_file_location("build_fuzz", FUZZ / "build_fuzz.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def build_fuzzer() -> Path:
    """The fuzz target (clang, -fsanitize=fuzzer,address,undefined); see fuzz_link.c's header."""
    if shutil.which("clang") is None:
        pytest.fail("clang (with libFuzzer) is required by this test and is not on PATH", pytrace=False)
    return load_builder().build()


def test_fuzz_link_60s_no_crash(tmp_path):
    exe = build_fuzzer()
    seeds = sorted((FUZZ / "corpus").iterdir())
    assert len(seeds) >= 3, "seed corpus missing: run firmware_c/fuzz/make_corpus.py"
    work = tmp_path / "corpus"
    work.mkdir()
    for s in seeds:
        shutil.copy(s, work / s.name)
    proc = subprocess.run([str(exe), f"-max_total_time={SECONDS}", "-timeout=10", "-rss_limit_mb=2048",
                           "-print_final_stats=1", f"-artifact_prefix={tmp_path}/", str(work)],
                          capture_output=True, text=True, timeout=SECONDS + 120, cwd=tmp_path)
    out = proc.stdout + proc.stderr
    found = [m for m in MARKERS if m in out]
    assert proc.returncode == 0 and not found, f"exit {proc.returncode}, {found}:\n{out[-6000:]}"
    assert not list(tmp_path.glob("crash-*")) and not list(tmp_path.glob("leak-*"))
    runs = int(re.search(r"stat::number_of_executed_units:\s*(\d+)", out).group(1))
    rate = int(re.search(r"stat::average_exec_per_sec:\s*(\d+)", out).group(1))
    assert runs > 10000, out[-3000:]
    print(f"fuzz_link: {runs} executions in {SECONDS} s ({rate}/s)")
