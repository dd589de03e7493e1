"""`make mutants`: mutation testing of the verdict functions with cosmic-ray (pinned in pyproject.toml).

    .venv/bin/python tests/mutants/run.py [--target NAME ...] [--list]

What is mutated, and by which tests each mutant must be caught, is tests/mutants/targets.toml: per
target a module, the functions (or single statements of a function) whose lines are mutated, and
the pytest arguments that select its tests. The mutants that cannot change behaviour are listed,
each with its reason, in tests/mutants/equivalent.toml.

How: the tracked and new files of the work tree are copied to build/mutants/tree (never mutating
the work tree itself, so a run can go on beside other work and an interrupted one leaves nothing
behind; the copy keeps its own build/ between runs). For each target, `cosmic-ray init` lists every
mutant of the module; the ones outside the target's lines, or of an operator not in targets.toml's
`operators`, are marked skipped in the session (a filter, as cosmic-ray's own cr-filter-* are); the
target's tests are run once unmutated (they must pass; their time sets the timeout), then
`cosmic-ray exec` runs them against each mutant, one at a time. Then each of the audit's mutants
(targets.toml's [[audit]]: hand-written ones no operator makes) is applied and its tests run.

Exit status: 0 when every mutant was killed or is listed as equivalent; 1 when one survived that is
not (each is printed with its diff and the entry to add to equivalent.toml if it really is one), or
an audit mutant survived; 2 on a bad configuration or tests that fail unmutated. The summary is
written to build/mutants/report.json.
"""
from __future__ import annotations

import argparse
import ast
import fcntl
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
OUT = REPO / "build" / "mutants"
TREE = OUT / "tree"
PY = sys.executable


def load(path: Path) -> dict:
    with open(path, "rb") as fh:
        return tomllib.load(fh)


# -- the copy --------------------------------------------------------------------------------------

def copy_tree() -> None:
    """The work tree's tracked and untracked-but-not-ignored files, as they are now, in TREE (its
    build/ kept: exports and firmware builds are keyed by content)."""
    files = subprocess.run(["git", "ls-files", "-z", "-c", "-o", "--exclude-standard"], cwd=REPO, check=True,
                           capture_output=True).stdout.decode().split("\0")
    TREE.mkdir(parents=True, exist_ok=True)
    for entry in TREE.iterdir():
        if entry.name != "build":
            shutil.rmtree(entry) if entry.is_dir() and not entry.is_symlink() else entry.unlink()
    for name in filter(None, files):
        src = REPO / name
        if not src.is_file() or name.startswith("build/"):
            continue
        dst = TREE / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)


def env() -> dict:
    e = dict(os.environ, PYTHONPATH=str(TREE), PYTHONDONTWRITEBYTECODE="1")
    e.pop("PYTEST_ADDOPTS", None)
    return e


# -- which lines -----------------------------------------------------------------------------------

def _defs(tree: ast.AST):
    """{qualified name: def node} of a module's functions and methods."""
    out = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[node.name] = node
        elif isinstance(node, ast.ClassDef):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    out[f"{node.name}.{sub.name}"] = sub
    return out


def _body_lines(fn) -> set[int]:
    body = fn.body
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]                                  # the docstring
    return {ln for stmt in body for ln in range(stmt.lineno, stmt.end_lineno + 1)}


def target_lines(module: Path, target: dict) -> dict[int, str]:
    """{line: the function it belongs to} of the lines a target mutates: the bodies of its
    ``functions``, and of its ``statements`` ({function, containing}) the smallest statement of
    that function whose first line contains the text (``only_line``: the lines that contain it)."""
    tree = ast.parse(module.read_text())
    defs = _defs(tree)
    text = module.read_text().splitlines()
    lines: dict[int, str] = {}
    for name in target.get("functions", []):
        if name not in defs:
            raise SystemExit(f"targets.toml: {target['name']}: no function {name!r} in {target['module']}")
        for ln in _body_lines(defs[name]):
            lines[ln] = name
    for st in target.get("statements", []):
        fn = defs.get(st["function"])
        if fn is None:
            raise SystemExit(f"targets.toml: {target['name']}: no function {st['function']!r} in {target['module']}")
        if st.get("only_line"):
            found = [ln for ln in _body_lines(fn) if st["containing"] in text[ln - 1]]
        else:
            stmts = [n for n in ast.walk(fn) if isinstance(n, ast.stmt) and n is not fn
                     and st["containing"] in text[n.lineno - 1]]
            best = min(stmts, key=lambda n: n.end_lineno - n.lineno) if stmts else None
            found = range(best.lineno, best.end_lineno + 1) if best else []
        if not found:
            raise SystemExit(f"targets.toml: {target['name']}: no statement of {st['function']} containing "
                             f"{st['containing']!r}")
        for ln in found:
            lines[ln] = st["function"]
    return lines


def run_group(cmd: list[str]) -> None:
    """Run ``cmd`` in the tree in a process group of its own, which goes down with this process
    (an interrupted run leaves no test running; the next run copies the tree afresh)."""
    proc = subprocess.Popen(cmd, cwd=TREE, env=env(), start_new_session=True)
    try:
        if proc.wait() != 0:
            raise SystemExit(f"{cmd[0]} exited with status {proc.returncode}")
    except BaseException:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        raise


# -- one target ------------------------------------------------------------------------------------

def pytest_cmd(args: list[str]) -> list[str]:
    return [PY, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *args]


def run_tests(args: list[str], timeout: float | None = None) -> tuple[int, float, str]:
    t0 = time.perf_counter()
    try:
        p = subprocess.run(pytest_cmd(args), cwd=TREE, env=env(), capture_output=True, text=True, timeout=timeout)
        return p.returncode, time.perf_counter() - t0, p.stdout[-3000:] + p.stderr[-2000:]
    except subprocess.TimeoutExpired:
        return -1, time.perf_counter() - t0, "timeout"


KEY = ("module", "function", "operator", "line", "mutated")


def mutated_line(diff: str) -> str:
    """The first line a mutant's diff adds, stripped."""
    return next((ln[1:].strip() for ln in diff.splitlines() if ln.startswith("+") and not ln.startswith("+++")), "")


def run_target(target: dict, operators: re.Pattern, exec_timeout_min: float) -> dict:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    name, module = target["name"], target["module"]
    path = TREE / module
    lines = target_lines(path, target)
    src = path.read_text().splitlines()
    code, base_s, out = run_tests(target["tests"])
    if code != 0:
        print(out)
        raise SystemExit(f"{name}: its tests fail unmutated (pytest exit {code}): fix them first")
    timeout = max(exec_timeout_min, 4 * base_s + 20)
    cfg = OUT / f"{name}.toml"
    session = OUT / f"{name}.sqlite"
    cmd = shlex.join(pytest_cmd(target["tests"]))
    cfg.write_text("[cosmic-ray]\n" + f"module-path = {json.dumps(module)}\n" + f"timeout = {timeout:.0f}\n"
                   + "excluded-modules = []\n" + f"test-command = {json.dumps(cmd)}\n"
                   + "[cosmic-ray.distributor]\nname = \"local\"\n")
    cr = str(Path(PY).with_name("cosmic-ray"))
    subprocess.run([cr, "init", str(cfg), str(session), "--force"], cwd=TREE, env=env(), check=True)
    with use_db(str(session), WorkDB.Mode.open) as db:
        skip = []
        for item in db.pending_work_items:
            m = item.mutations[0]
            if m.start_pos[0] not in lines or not operators.fullmatch(m.operator_name):
                skip.append(item.job_id)
        if skip:
            db.set_multiple_results(skip, WorkResult(output="outside the verdict's lines or operators",
                                                     worker_outcome=WorkerOutcome.SKIPPED))
        todo = db.num_work_items - len(skip)
    print(f"[{name}] {module}: {todo} mutants on {len(lines)} lines ({', '.join(sorted(set(lines.values())))}); "
          f"tests unmutated {base_s:.1f} s, timeout {timeout:.0f} s", flush=True)
    t0 = time.perf_counter()
    run_group([cr, "exec", str(cfg), str(session)])
    wall = time.perf_counter() - t0
    rows = []
    with use_db(str(session), WorkDB.Mode.open) as db:
        done = sorted(db.completed_work_items, key=lambda ir: (ir[0].mutations[0].start_pos, ir[0].mutations[0].operator_name))
        for item, result in done:
            if result.worker_outcome == WorkerOutcome.SKIPPED:
                continue
            m = item.mutations[0]
            line = src[m.start_pos[0] - 1].strip()
            outcome = ("no-test" if result.worker_outcome == WorkerOutcome.NO_TEST else
                       "error" if result.worker_outcome != WorkerOutcome.NORMAL else str(result.test_outcome.value))
            rows.append({"module": module, "function": lines[m.start_pos[0]], "operator": m.operator_name,
                         "line": line, "mutated": mutated_line(result.diff or ""),
                         "lineno": m.start_pos[0], "outcome": outcome,
                         "timeout": (result.output or "") == "timeout", "diff": result.diff or "",
                         "output": (result.output or "")[-1500:] if outcome == "error" else ""})
    return {"name": name, "module": module, "mutants": rows, "wall_s": wall, "tests_s": base_s}


def run_audit(audit: dict) -> dict:
    path = TREE / audit["module"]
    text = path.read_text()
    if text.count(audit["old"]) != 1:
        raise SystemExit(f"targets.toml: audit {audit['name']!r}: {audit['old']!r} is not once in {audit['module']}")
    path.write_text(text.replace(audit["old"], audit["new"]))
    try:
        code, wall, out = run_tests(audit["tests"], timeout=1800)
    finally:
        path.write_text(text)
    return {"name": audit["name"], "module": audit["module"], "killed": code != 0, "wall_s": wall,
            "killed_by": re.findall(r"^FAILED (\S+)", out, re.M)}


# -- the verdict -----------------------------------------------------------------------------------

def _matches(row: dict, eq: dict) -> bool:
    return all(row[k] == eq.get(k) for k in KEY)


def toml_entry(row: dict) -> str:
    return "[[equivalent]]\n" + "".join(f"{k} = {toml_str(row[k])}\n" for k in KEY) + 'reason = "..."\n'


def toml_str(v: str) -> str:
    """A TOML literal string when it can be one (no quote, no newline), else a basic one."""
    return f"'{v}'" if "'" not in v and "\n" not in v else json.dumps(v)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--target", action="append", help="only these targets (by name); default all, and the audit")
    ap.add_argument("--no-audit", action="store_true", help="skip the audit's hand-written mutants")
    ap.add_argument("--list", action="store_true", help="list the targets and their lines, run nothing")
    a = ap.parse_args(argv)
    cfg = load(HERE / "targets.toml")
    equivalents = load(HERE / "equivalent.toml").get("equivalent", [])
    for eq in equivalents:
        if not str(eq.get("reason", "")).strip() or eq["reason"].strip() == "...":
            print(f"equivalent.toml: {eq.get('module')}::{eq.get('function')} {eq.get('operator')}: no reason given")
            return 2
    operators = re.compile("|".join(f"(?:{o})" for o in cfg["operators"]))
    targets = [t for t in cfg["target"] if not a.target or t["name"] in a.target]
    if a.target and len(targets) != len(set(a.target)):
        print(f"unknown target in {a.target}: known {[t['name'] for t in cfg['target']]}")
        return 2
    if a.list:
        for t in targets:
            lines = target_lines(REPO / t["module"], t)
            print(f"{t['name']}: {t['module']} lines {min(lines)}-{max(lines)} ({len(lines)}), tests: {' '.join(t['tests'])}")
        return 0
    OUT.mkdir(parents=True, exist_ok=True)
    lock = open(OUT / "lock", "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        print(f"another make mutants is running on {TREE}")
        return 2
    copy_tree()
    t0 = time.perf_counter()
    results = [run_target(t, operators, cfg.get("timeout_min_s", 60)) for t in targets]
    audits = [] if a.no_audit or a.target else [run_audit(x) for x in cfg.get("audit", [])]
    wall = time.perf_counter() - t0

    survivors, explained, errors, used = [], [], [], set()
    for r in results:
        for row in r["mutants"]:
            if row["outcome"] == "survived":
                eq = next((i for i, e in enumerate(equivalents) if _matches(row, e)), None)
                if eq is None:
                    survivors.append(row)
                else:
                    used.add(eq)
                    explained.append({**row, "reason": equivalents[eq]["reason"]})
            elif row["outcome"] in ("error", "incompetent"):
                errors.append(row)
    n = sum(len(r["mutants"]) for r in results)
    killed = sum(row["outcome"] == "killed" for r in results for row in r["mutants"])
    print(f"\nmutants: {n} run, {killed} killed ({sum(row['timeout'] for r in results for row in r['mutants'])} by "
          f"timeout), {len(explained)} equivalent, {len(survivors)} unexplained survivors, {len(errors)} errors; "
          f"{wall / 60:.1f} min")
    for r in results:
        ms = r["mutants"]
        print(f"  {r['name']:14s} {r['module']:32s} {len(ms):4d} mutants, {sum(m['outcome'] == 'killed' for m in ms):4d} "
              f"killed, {r['wall_s'] / 60:5.1f} min")
    for x in audits:
        print(f"  audit: {x['name']}: {'killed by ' + ', '.join(x['killed_by'] or ['(a failing test)']) if x['killed'] else 'SURVIVED'}")
    for row in explained:
        print(f"  equivalent: {row['module']}:{row['lineno']} {row['function']} {row['operator']}: {row['reason']}")
    stale = [e for i, e in enumerate(equivalents) if i not in used
             and (not a.target or e["module"] in {t["module"] for t in targets})]
    for e in stale:
        print(f"  note: equivalent.toml lists {e['module']}::{e['function']} {e['operator']} {e['line']!r}, "
              "which did not survive this run (killed now, or the line changed): remove it")
    for row in errors:
        print(f"\nERROR {row['module']}:{row['lineno']} {row['operator']}\n{row['output']}")
    for row in survivors:
        print(f"\nSURVIVED {row['module']}:{row['lineno']} ({row['function']}) {row['operator']}\n{row['diff']}\n"
              f"  kill it with a test, or if it cannot change behaviour add to tests/mutants/equivalent.toml:\n"
              + "\n".join("    " + ln for ln in toml_entry(row).splitlines()))
    (OUT / "report.json").write_text(json.dumps({"wall_s": wall, "mutants": n, "killed": killed,
                                                 "equivalent": explained, "survivors": survivors, "errors": errors,
                                                 "audit": audits, "targets": results}, indent=1))
    bad = bool(survivors or errors or any(not x["killed"] for x in audits))
    print("\nmake mutants: " + ("FAILED" if bad else "every mutant killed or explained"))
    return 1 if bad else 0


if __name__ == "__main__":
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    sys.exit(main())
