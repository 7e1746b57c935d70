#!/usr/bin/env python3
"""Check the user-facing Markdown for what a reader cannot follow.

Run from anywhere: `python3 scripts/check-docs.py [ROOT]` (ROOT defaults to the repository that
holds this script). Exits 1 and prints `file:line: problem` for every finding, 0 when clean.
Standard library only, so CI runs it before anything is built.

Files checked: README.md, CHANGELOG.md, docs/*.md, docs/perf/*.md, and every README.md /
FORMAT.md under crates/.

Rules (each is a plain text scan, no Markdown parser):

1. Machine paths. `/tmp/`, `/home/`, `/root/`, `/work/`, `/Users/`, `/var/folders/` and Windows
   drive paths (`C:\\`) are refused anywhere in the text, code blocks included: a command that
   writes there only works on the machine it ran on. Commands write to relative folders such as
   `tactile-grasp-out/...` instead.
2. Files outside the repository. `shared/...`, `../reference/`, `NOTES` (a file, or "NOTES item N")
   and `FACTS §N` (the reference notes on the Mico) are refused: a reader of the repository does not
   have them. A fact from the paper names the paper's section.
3. Relative links. `[text](target)` whose target is not a URL or an anchor must name an existing
   file or folder, resolved from the Markdown file's own folder (an `#anchor` suffix is dropped).
4. Backticked repository paths. A backticked token without spaces that starts with a top-level
   folder of the repository (`crates/`, `docs/`, `scripts/`, `src/`, `tests/`, `examples/`, ...)
   or is a root file (`Cargo.toml`, `README.md`, ...) must exist. A `:line` or `:line-line` suffix
   is dropped; a token with `*` is a glob that must match something. Output folders
   (`tactile-grasp-out/`) are not repository paths and are not checked.
5. Rust API paths. A path `tg_xxx::a::b::Item` (or `tactile_grasp::...`, the command line's crate,
   which has no library and is therefore always stale) is resolved against the source:
   - the crate `tg_xxx` must be a package `tg-xxx` under `crates/` (its `Cargo.toml` `name`);
   - each following lowercase segment that names a module of the current module (a file
     `a.rs` / `a/mod.rs` beside it, or `mod a` in it) is entered;
   - the first segment that is not a module must be an item of the current module: defined there
     (`fn`, `struct`, `enum`, `trait`, `type`, `const`, `static`, `mod`, `macro_rules!`) or
     re-exported by a `pub use` (by name, in a `{...}` list, or `as` that name; a `pub use m::*`
     of a sibling module is followed);
   - any segments after the item (a method, a variant, an associated constant) must occur as a
     word somewhere in the crate's `src/`.
   A path that ends in `::` or `_` (a prefix such as `tg_input::MAX_`) checks its modules only.
   Paths of other crates (`rapier3d::...`, `std::...`) are not checked.
"""

from __future__ import annotations

import glob
import os
import re
import sys
from pathlib import Path

MACHINE_PATH = re.compile(r"(?<![\w.~-])(/tmp/|/home/|/root/|/work/|/Users/|/var/folders/|[A-Z]:\\)")
OUTSIDE = re.compile(r"(?<![\w/.-])(shared/[\w./-]+|NOTES(?:\.md)?(?: items?)?|FACTS(?:\.md)? §|\.\./reference/)")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
BACKTICK = re.compile(r"`([^`\n]+)`")
RUST_PATH = re.compile(r"\b((?:tg_[a-z0-9_]+|tactile_grasp)(?:::[A-Za-z0-9_]*)+)")
TOP_FILES = {
    "Cargo.toml",
    "Cargo.lock",
    "README.md",
    "CHANGELOG.md",
    "pyproject.toml",
}
NOT_REPO = ("tactile-grasp-out",)
ITEM_KINDS = r"(?:fn|struct|enum|trait|type|const|static|mod|union|macro_rules!)"


def checked_files(root: Path) -> list[Path]:
    files = [root / "README.md", root / "CHANGELOG.md"]
    files += sorted((root / "docs").glob("*.md"))
    files += sorted((root / "docs" / "perf").glob("*.md"))
    for name in ("README.md", "FORMAT.md"):
        files += sorted((root / "crates").glob(f"*/{name}"))
        files += sorted((root / "crates").glob(f"*/*/{name}"))
    return [f for f in files if f.is_file()]


def top_folders(root: Path) -> set[str]:
    return {
        p.name
        for p in root.iterdir()
        if p.is_dir() and not p.name.startswith(".") and p.name not in ("target",) + NOT_REPO
    } | {".ci"}


class Crates:
    """Source lookups for the workspace's crates, by their Rust name (`tg_sim`)."""

    def __init__(self, root: Path) -> None:
        self.src: dict[str, Path] = {}
        for manifest in sorted((root / "crates").glob("*/Cargo.toml")):
            m = re.search(r'^name\s*=\s*"([^"]+)"', manifest.read_text(), re.M)
            if m:
                lib = manifest.parent / "src"
                if (lib / "lib.rs").is_file():
                    self.src[m.group(1).replace("-", "_")] = lib
        self._words: dict[str, set[str]] = {}

    def words(self, crate: str) -> set[str]:
        if crate not in self._words:
            found: set[str] = set()
            for path in self.src[crate].rglob("*.rs"):
                found.update(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", path.read_text()))
            self._words[crate] = found
        return self._words[crate]


def module_children(module: Path) -> Path:
    """The folder that holds a module's child module files."""
    if module.name in ("lib.rs", "mod.rs"):
        return module.parent
    return module.with_suffix("")


def submodule(module: Path, name: str) -> Path | None:
    text = module.read_text()
    if not re.search(rf"^\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+{name}\s*[;{{]", text, re.M):
        return None
    folder = module_children(module)
    for candidate in (folder / f"{name}.rs", folder / name / "mod.rs"):
        if candidate.is_file():
            return candidate
    return module  # an inline `mod name { ... }`: its items are in this file


def defines(module: Path, name: str, seen: set[Path] | None = None) -> bool:
    seen = seen or set()
    if module in seen:
        return False
    seen.add(module)
    text = module.read_text()
    if re.search(rf"\b{ITEM_KINDS}\s+{name}\b", text):
        return True
    for use in re.finditer(r"\bpub(?:\([^)]*\))?\s+use\s+([^;]+);", text, re.S):
        body = use.group(1)
        if re.search(rf"(?:::|\{{|,|\s|^)\s*{name}\s*(?:[,}}]|$)", body) or re.search(
            rf"\bas\s+{name}\b", body
        ):
            return True
        glob_use = re.fullmatch(r"\s*(?:self::|crate::)?([a-z0-9_]+)::\*\s*", body)
        if glob_use:
            child = submodule(module, glob_use.group(1))
            if child and defines(child, name, seen):
                return True
    return False


def resolve(path: str, crates: Crates) -> str | None:
    """None when the path resolves, else why not."""
    segments = path.split("::")
    crate = segments[0]
    if crate == "tactile_grasp":
        return "`tactile_grasp` is the command line, not a library: name the crate that has the item"
    if crate not in crates.src:
        return f"no crate `{crate}` under crates/"
    module = crates.src[crate] / "lib.rs"
    rest = segments[1:]
    prefix_only = path.endswith("::") or path.endswith("_")
    if rest and rest[-1] == "":
        rest = rest[:-1]
    for i, seg in enumerate(rest):
        last = i == len(rest) - 1
        if last and prefix_only:
            return None
        child = submodule(module, seg) if seg[:1].islower() else None
        if child is not None:
            module = child
            continue
        if not defines(module, seg):
            where = module.relative_to(crates.src[crate].parent.parent.parent)
            return f"`{seg}` is not defined or re-exported in {where}"
        missing = [s for s in rest[i + 1 :] if s and s not in crates.words(crate)]
        if missing:
            return f"`{'::'.join(missing)}` does not occur in {crate}'s source"
        return None
    return None


def check_file(md: Path, root: Path, crates: Crates, tops: set[str]) -> list[str]:
    problems = []
    rel = md.relative_to(root)
    for number, line in enumerate(md.read_text().splitlines(), 1):
        where = f"{rel}:{number}"
        for m in MACHINE_PATH.finditer(line):
            problems.append(f"{where}: machine path `{m.group(1)}` (write to a relative folder)")
        for m in OUTSIDE.finditer(line):
            problems.append(f"{where}: `{m.group(1)}` is outside the repository")
        for m in LINK.finditer(line):
            target = m.group(1)
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            target = target.split("#", 1)[0]
            if target and not (md.parent / target).exists():
                problems.append(f"{where}: link to a missing file `{target}`")
        for m in BACKTICK.finditer(line):
            token = m.group(1).strip()
            if " " in token or token.startswith(NOT_REPO):
                continue
            token = re.sub(r":\d+(?:-\d+)?(?:,\d+(?:-\d+)?)*$", "", token)
            first = token.split("/", 1)[0]
            if not (("/" in token and first in tops) or token in TOP_FILES):
                continue
            if "*" in token:
                if not glob.glob(str(root / token)):
                    problems.append(f"{where}: `{token}` matches no file")
            elif not (root / token).exists():
                problems.append(f"{where}: `{token}` does not exist")
        for m in RUST_PATH.finditer(line):
            why = resolve(m.group(1), crates)
            if why:
                problems.append(f"{where}: stale API path `{m.group(1)}`: {why}")
    return problems


def main() -> int:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent)
    root = root.resolve()
    crates = Crates(root)
    tops = top_folders(root)
    problems = []
    files = checked_files(root)
    for md in files:
        problems += check_file(md, root, crates, tops)
    for problem in problems:
        print(problem)
    if problems:
        print(f"check-docs: {len(problems)} problem(s) in {len(files)} files", file=sys.stderr)
        return 1
    print(f"check-docs: {len(files)} files clean")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONDONTWRITEBYTECODE", "1")
    sys.exit(main())
