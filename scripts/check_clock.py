"""No operator that runs on flow time reads the wall clock for it (docs/flow-time.md).

In a `clock: sim` flow every deadline, age, timeout and stamp must count the flow's time,
which the SDK gives (`hitl_sdk::now()`, `now_ns()`, `Events` timers). This finds, in the
non-test code of every operator kind whose `CLOCK` is `Follows` or `Master`, a call that reads
the wall clock or sleeps on it. A line that does so on purpose — timing a computation, pacing a
disk flush — says why in a `// wall clock: ...` comment on it or up to three lines above.

    python3 scripts/check_clock.py              # check
    python3 scripts/check_clock.py --self-test  # prove it refuses a planted call
"""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
WALL = re.compile(r"\b(Instant::now\(\)|SystemTime::now\(\)|thread::sleep\(|Rate::new\()")
ROLE = re.compile(r"const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::(Follows|Master)")
ALLOW = "// wall clock:"


def flow_time_operators():
    """Operator crates whose kind runs on flow time."""
    for crate in sorted((ROOT / "operators").iterdir()):
        src = crate / "src"
        if src.is_dir() and any(ROLE.search(f.read_text()) for f in src.rglob("*.rs")):
            yield crate


def offenders_in(path, text):
    """(path, line number, line) of every unexplained wall-clock read before the tests."""
    lines = text.split("\n")
    found = []
    for i, line in enumerate(lines):
        if line.strip().startswith("#[cfg(test)]"):
            break  # test modules sit at the end of a file
        if line.strip().startswith("//"):
            continue
        explained = any(ALLOW in l for l in lines[max(0, i - 3) : i + 1])
        if WALL.search(line) and not explained:
            found.append((path, i + 1, line.strip()))
    return found


def is_test_file(path):
    return path.name in ("tests.rs", "props.rs") or "tests" in path.parts


def check():
    found = []
    for crate in flow_time_operators():
        for path in sorted((crate / "src").rglob("*.rs")):
            if not is_test_file(path.relative_to(crate / "src")):
                found += offenders_in(path.relative_to(ROOT), path.read_text())
    return found


def self_test():
    planted = "fn f() {\n    let t = Instant::now();\n}\n"
    explained = "fn f() {\n    // wall clock: how long inference took\n    let t = Instant::now();\n}\n"
    in_tests = "fn f() {}\n#[cfg(test)]\nmod tests {\n    fn g() { let t = Instant::now(); }\n}\n"
    cases = [
        ("a planted wall-clock read is found", len(offenders_in("x.rs", planted)) == 1),
        ("an explained one is not", not offenders_in("x.rs", explained)),
        ("one in the tests is not", not offenders_in("x.rs", in_tests)),
        ("the sim is checked", any(c.name == "sim" for c in flow_time_operators())),
    ]
    for what, ok in cases:
        print(f"check-clock self-test: {what}: {'ok' if ok else 'WRONG'}")
    return all(ok for _, ok in cases)


if __name__ == "__main__":
    if "--self-test" in sys.argv:
        sys.exit(0 if self_test() else 1)
    offenders = check()
    for path, line, text in offenders:
        print(
            f"{path}:{line}: reads the wall clock in an operator that runs on flow time: "
            f"`{text}`\n  use hitl_sdk::now() / now_ns() / an Events timer, or say why with "
            f"`{ALLOW} ...`"
        )
    sys.exit(1 if offenders else 0)
