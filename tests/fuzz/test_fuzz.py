"""libFuzzer on the firmware (firmware_c/fuzz: fuzz_link.c, the link; fuzz_upload.c, trajectory
uploads and commands) with the real generated exact controller linked in, under ASan and UBSan,
RUNS executions each from the committed seed corpora, through the documented command
(`build_fuzz.py run`, which also replays the corpus through a coverage build).

Zero crashes, zero sanitizer reports, zero invariant breaches (the targets abort on one): the
command's exit status must be 0 and its output must carry none of the sanitizers' or libFuzzer's
crash markers; the corpora must reach every function of tilt_fw.c. The 10-million-execution run
is documented in firmware_c/fuzz/README.md.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent.parent
FUZZ = REPO / "firmware_c" / "fuzz"
RUNS = 15_000   # a smoke run (a count, not a time: a loaded machine runs as many): the seed corpus
                # gives the coverage, the run finds shallow crashes
MARKERS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:", "UndefinedBehaviorSanitizer",
           "deadly signal", "Test unit written", "==ERROR", "timeout after", "out-of-memory")


def test_fuzz_targets_briefly_no_crash_and_coverage(tmp_path):
    for tool in ("clang", "llvm-profdata", "llvm-cov"):
        if shutil.which(tool) is None:
            pytest.fail(f"{tool} is required by this test and is not on PATH (Debian clang-14, llvm-14)",
                        pytrace=False)
    for target, seeds in (("link", FUZZ / "corpus"), ("upload", FUZZ / "corpus_upload")):
        assert len(list(seeds.iterdir())) >= 3, f"{target} seed corpus missing: run firmware_c/fuzz/make_corpus.py"
    proc = subprocess.run([sys.executable, str(FUZZ / "build_fuzz.py"), "run", f"--runs={RUNS}",
                           f"--corpus={tmp_path / 'corpus'}"], capture_output=True, text=True,
                          timeout=600, cwd=REPO)
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    for r in summary["targets"]:
        log = Path(r["log"]).read_text(errors="replace")
        found = [m for m in MARKERS if m in log]
        assert r["clean"] and not found and not r["artifacts"], (r["target"], found, log[-4000:])
        assert r["executions"] >= RUNS, r
        print(f"{r['target']}: {r['executions']} executions in {r['wall_s']} s ({r['exec_per_s']}/s), "
              f"corpus {r['corpus_before']} -> {r['corpus_after']}")
    fw = summary["coverage"]["tilt_fw.c"]
    assert fw["functions"]["covered"] == fw["functions"]["count"], fw
    assert fw["lines"]["percent"] >= 95.0, (fw, summary["coverage"]["tilt_fw.c uncovered lines"])
    print(f"tilt_fw.c coverage: {fw}")
