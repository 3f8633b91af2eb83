#!/usr/bin/env python3
"""Keeps the layers honest (docs/architecture.md).

Internal edges are read from every workspace member's Cargo.toml — normal, dev and build
dependencies, target-specific ones included — so a test or a bench cannot reach across a layer
that `cargo tree --edges normal` would not show:

    hitl-schemas   nothing internal
    hitl-sdk       hitl-schemas
    hitl-launch    hitl-sdk, hitl-schemas
    hitl-testkit   hitl-sdk, hitl-schemas            (dev-only: nobody's normal dependency)
    hitl-tag-pattern   nothing internal              (a leaf: the tag36h11 cells, for operators)
    hitl-recording     hitl-schemas                  (the recording format, for recorder and player)
    hitl-view      hitl-sdk, hitl-schemas, hitl-recording   (the live view; a tool, like the launcher)
    operators/*    hitl-sdk, hitl-schemas, the leaves; hitl-testkit as a dev-dependency only
    hitl-bench     anything but the CLI
    hitl-flow, hitl-flow-e2e   anything

External rules come from `cargo tree`: what an operator links through the SDK.

`--self-test` runs the manifest check on planted workspaces (an operator that dev-depends on
another operator, one that depends on the launcher, a leaf that depends on the SDK, the view that
depends on the launcher, an operator that depends on the view) and fails unless each is refused,
and ones where an operator uses the leaf and the view uses the recording format, which must pass.
"""

from __future__ import annotations

import glob
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

SCHEMAS, SDK, LAUNCH, TESTKIT = "hitl-schemas", "hitl-sdk", "hitl-launch", "hitl-testkit"
CLI, BENCH, E2E = "hitl-flow", "hitl-bench", "hitl-flow-e2e"
# The live view: reads a flow through the SDK's keys, encodes with the recording format.
VIEW = "hitl-view"
# Leaves: code operators share, since they may not depend on each other; a leaf depends on
# nothing internal but hitl-schemas, so an operator using one reaches no other layer through it.
TAG_PATTERN, PINHOLE, RECORDING = "hitl-tag-pattern", "hitl-pinhole", "hitl-recording"
# Each leaf, and the internal crates it may itself depend on.
LEAVES = {TAG_PATTERN: set(), PINHOLE: set(), RECORDING: {SCHEMAS}}

# What each crate's tree (normal edges) must never contain, and why.
FORBIDDEN_IN_TREE = {
    SCHEMAS: {"zenoh", "tokio", "ort", "mcap"},  # messages are plain data
    SDK: {"marked-yaml", "mcap", "ort", LAUNCH},  # an operator links this
    RECORDING: {"zenoh", "tokio", "ort"},  # a file format reads without a network
    VIEW: {"ort", "marked-yaml", LAUNCH},  # shows a flow; runs nothing, parses no flow file
}
# What a crate must not name itself (Zenoh's QUIC link brings tokio, x509-parser and rcgen).
FORBIDDEN_DIRECT = {SDK: {"tokio", "x509-parser", "rcgen", "marked-yaml"}}


def members(root: Path) -> dict[str, tuple[Path, dict]]:
    """Workspace members by package name: (directory, parsed manifest)."""
    workspace = tomllib.loads((root / "Cargo.toml").read_text())["workspace"]
    found = {}
    for pattern in workspace["members"]:
        for directory in sorted(glob.glob(str(root / pattern))):
            manifest = Path(directory) / "Cargo.toml"
            if manifest.is_file():
                parsed = tomllib.loads(manifest.read_text())
                found[parsed["package"]["name"]] = (Path(directory), parsed)
    return found


def dependency_tables(manifest: dict):
    """(kind, table) for every dependency table of a manifest, target-specific ones included."""
    for kind in ("dependencies", "dev-dependencies", "build-dependencies"):
        yield kind, manifest.get(kind, {})
        for target in manifest.get("target", {}).values():
            yield kind, target.get(kind, {})


def internal_edges(manifest: dict, internal: set[str]):
    """(kind, dependency) for each dependency on another workspace member."""
    for kind, table in dependency_tables(manifest):
        for name, spec in table.items():
            package = spec.get("package", name) if isinstance(spec, dict) else name
            if package in internal:
                yield kind, package


def allowed(name: str, directory: Path, kind: str, dependency: str, root: Path) -> bool:
    operator = directory.parent == root / "operators"
    if dependency == TESTKIT and kind != "dev-dependencies":
        return False
    if name == SCHEMAS:
        return False
    if name in LEAVES:
        return dependency in LEAVES[name]
    if name == VIEW:
        return dependency in (SCHEMAS, SDK, RECORDING)
    if name == SDK:
        return dependency == SCHEMAS or (dependency == TESTKIT and kind == "dev-dependencies")
    if name in (LAUNCH, TESTKIT):
        return dependency in (SCHEMAS, SDK) or (name == LAUNCH and dependency == TESTKIT)
    if operator:
        return dependency in (SCHEMAS, SDK, TESTKIT) or dependency in LEAVES
    if name == BENCH:
        return dependency != CLI
    return name in (CLI, E2E)


def check_manifests(root: Path) -> list[str]:
    crates = members(root)
    internal = set(crates)
    errors = []
    for name, (directory, manifest) in sorted(crates.items()):
        for kind, dependency in internal_edges(manifest, internal):
            if not allowed(name, directory, kind, dependency, root):
                where = directory.relative_to(root) / "Cargo.toml"
                errors.append(f"layers: {name} ({where}) may not depend on {dependency} [{kind}]")
    return errors


def cargo_tree(package: str, depth: str | None = None) -> set[str]:
    command = ["cargo", "tree", "-p", package, "--edges", "normal", "--prefix", "none",
               "--format", "{p}"]
    if depth:
        command += ["--depth", depth]
    out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def check_trees() -> list[str]:
    errors = []
    for package, forbidden in FORBIDDEN_IN_TREE.items():
        bad = sorted(cargo_tree(package) & forbidden)
        if bad:
            errors.append(f"layers: {package} must not link {', '.join(bad)} (cargo tree -p {package} -i {bad[0]})")
    for package, forbidden in FORBIDDEN_DIRECT.items():
        bad = sorted((cargo_tree(package, depth="1") - {package}) & forbidden)
        if bad:
            errors.append(f"layers: {package} must not depend on {', '.join(bad)} itself")
    return errors


def plant(root: Path, crates: dict[str, dict[str, dict]]) -> None:
    """A workspace of manifests only: {relative dir: {table: {dependency: spec}}}."""
    names = {d: Path(d).name if not d.startswith("operators/") else f"hitl-op-{Path(d).name}"
             for d in crates}
    names.update({"schemas": SCHEMAS, "sdk": SDK, "launch": LAUNCH,
                  "support/tag-pattern": TAG_PATTERN, "recording": RECORDING, "view": VIEW})
    (root / "Cargo.toml").write_text(
        "[workspace]\nmembers = [" + ", ".join(f'"{d}"' for d in crates) + "]\n")
    for directory, tables in crates.items():
        (root / directory).mkdir(parents=True)
        text = f'[package]\nname = "{names[directory]}"\n'
        for table, deps in tables.items():
            text += f"[{table}]\n" + "".join(f"{d} = {{ path = \"x\" }}\n" for d in deps)
        (root / directory / "Cargo.toml").write_text(text)


def self_test() -> int:
    base = {"schemas": {}, "sdk": {"dependencies": {SCHEMAS: {}}},
            "launch": {"dependencies": {SDK: {}}}}
    cases = [
        ("a clean workspace", {"operators/a": {"dependencies": {SDK: {}}}}, None),
        ("operators using the tag-pattern leaf",
         {"operators/a": {"dependencies": {SDK: {}, TAG_PATTERN: {}}},
          "operators/b": {"dev-dependencies": {TAG_PATTERN: {}}},
          "support/tag-pattern": {}}, None),
        ("the tag-pattern leaf depending on the SDK",
         {"operators/a": {"dependencies": {TAG_PATTERN: {}}},
          "support/tag-pattern": {"dependencies": {SDK: {}}}},
         "hitl-tag-pattern (support/tag-pattern/Cargo.toml) may not depend on hitl-sdk [dependencies]"),
        ("an operator dev-depending on another operator",
         {"operators/a": {"dependencies": {SDK: {}}},
          "operators/b": {"dev-dependencies": {"hitl-op-a": {}}}},
         "hitl-op-b (operators/b/Cargo.toml) may not depend on hitl-op-a [dev-dependencies]"),
        ("an operator depending on the launcher",
         {"operators/a": {"dependencies": {LAUNCH: {}}}},
         "hitl-op-a (operators/a/Cargo.toml) may not depend on hitl-launch [dependencies]"),
        ("the view using the SDK and the recording format",
         {"recording": {"dependencies": {SCHEMAS: {}}},
          "view": {"dependencies": {SDK: {}, RECORDING: {}, SCHEMAS: {}}}}, None),
        ("the view depending on the launcher",
         {"view": {"dependencies": {LAUNCH: {}}}},
         "hitl-view (view/Cargo.toml) may not depend on hitl-launch [dependencies]"),
        ("an operator depending on the view",
         {"view": {}, "operators/a": {"dependencies": {VIEW: {}}}},
         "hitl-op-a (operators/a/Cargo.toml) may not depend on hitl-view [dependencies]"),
        ("the SDK building with the launcher",
         {"operators/a": {}, "sdk": {"build-dependencies": {LAUNCH: {}}}},
         "hitl-sdk (sdk/Cargo.toml) may not depend on hitl-launch [build-dependencies]"),
    ]
    failed = 0
    for what, extra, expected in cases:
        with tempfile.TemporaryDirectory() as tmp:
            plant(Path(tmp), {**base, **extra})
            errors = check_manifests(Path(tmp))
        ok = (not errors) if expected is None else any(expected in e for e in errors)
        print(f"check-layers self-test: {what}: {'ok' if ok else 'WRONG'} {errors or ''}")
        failed += not ok
    return 1 if failed else 0


def main() -> int:
    if sys.argv[1:] == ["--self-test"]:
        return self_test()
    root = Path(__file__).resolve().parent.parent
    errors = check_manifests(root) + check_trees()
    for error in errors:
        print(error)
    if not errors:
        print("layers: ok")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
