"""Sum the --cpu-report records (tests/conftest.py) by test file, largest first:
    python tests/cpu_report.py build/cpu.jsonl.*"""
import collections
import json
import sys


def main(paths) -> None:
    by_file, by_test = collections.Counter(), []
    walls = collections.Counter()
    for p in paths:
        for line in open(p):
            r = json.loads(line)
            by_file[r["test"].split("::")[0]] += r["cpu_s"]
            walls[r["test"].split("::")[0]] += r["wall_s"]
            by_test.append((r["cpu_s"], r["test"]))
    total = sum(by_file.values())
    print(f"{total:.0f} CPU s in all ({len(by_test)} tests)")
    for f, c in by_file.most_common(40):
        print(f"{c:8.1f} CPU s {walls[f]:8.1f} wall s  {f}")
    print("\nslowest tests by CPU:")
    for c, t in sorted(by_test, reverse=True)[:30]:
        print(f"{c:8.1f}  {t}")


if __name__ == "__main__":
    main(sys.argv[1:])
