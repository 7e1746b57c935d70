#!/usr/bin/env python3
"""Lists the crates whose features differ between the graph `cargo test --workspace` builds and
the graph of the test wheel (`-p tg-py --features test-build-reuse`, what scripts/test-python.sh
builds through pip). Every such crate, and everything above it, is compiled twice, so keep the
list empty: add what it reports to the `test-build-reuse` feature of crates/py/Cargo.toml.

    python3 scripts/wheel-features.py        # exit status 1 when a crate differs
"""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def host_triple() -> str:
    out = subprocess.run(["rustc", "-vV"], capture_output=True, text=True, check=True).stdout
    return next(line.split()[1] for line in out.splitlines() if line.startswith("host:"))


def features(args: list[str]) -> dict[str, set[frozenset[str]]]:
    """Per package, the feature sets it is built with. `--target` makes cargo tree show a
    crate that proc macros or build scripts use as a separate host node, as cargo builds it."""
    out = subprocess.run(
        ["cargo", "tree", "--locked", "--target", host_triple(), "--prefix", "none",
         "-f", "{p} {f}", "-e", *args],
        capture_output=True, text=True, check=True, cwd=ROOT,
    ).stdout
    graph: dict[str, set[frozenset[str]]] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) < 2 or not parts[1].startswith("v"):
            continue
        listed = parts[2] if len(parts) > 2 and not parts[2].startswith("(") else ""
        graph.setdefault(f"{parts[0]} {parts[1]}", set()).add(
            frozenset(f for f in listed.split(",") if f))
    return graph


def main() -> int:
    tests = features(["features,normal,dev", "--workspace"])
    wheel = features(["features,normal", "-p", "tg-py", "--features", "test-build-reuse"])
    differ = [(name, tests[name] - sets, sets - tests[name])
              for name, sets in sorted(wheel.items()) if name in tests and tests[name] != sets]
    for name, only_tests, only_wheel in differ:
        show = lambda sets: [sorted(s) for s in sets]  # noqa: E731
        print(f"{name}: tests build {show(only_tests)}, the wheel {show(only_wheel)}")
    print(f"{len(differ)} crate(s) with different features in the test build and the test wheel")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
