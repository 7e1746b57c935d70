"""Tests of scripts/check-docs.py: it passes on the repository's docs, and fails on a scratch copy
with one planted fault of each kind (a temporary-folder path, a link to a missing file, a stale
Rust API path, a reference to a file outside the repository, a missing backticked path).

    python3 tests/docs/test_check_docs.py     # standard library only; run by scripts/test.sh
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "scripts" / "check-docs.py"
# What a scratch copy leaves out: build output, history, and generated folders.
SKIP = shutil.ignore_patterns(
    "target", ".git", ".venv", "tactile-grasp-out", "tactile-grasp-bench", "__pycache__", "*.so"
)


def run_check(root: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(CHECK), str(root)], capture_output=True, text=True, check=False
    )


class CheckDocs(unittest.TestCase):
    def setUp(self) -> None:
        self.scratch = Path(tempfile.mkdtemp(prefix="check-docs-"))
        self.copy = self.scratch / "repo"
        shutil.copytree(ROOT, self.copy, ignore=SKIP, symlinks=True)

    def tearDown(self) -> None:
        shutil.rmtree(self.scratch)

    def plant(self, text: str, file: str = "docs/BENCH.md") -> subprocess.CompletedProcess[str]:
        with open(self.copy / file, "a") as f:
            f.write("\n" + text + "\n")
        return run_check(self.copy)

    def assert_fails(self, result: subprocess.CompletedProcess[str], needle: str) -> None:
        self.assertEqual(result.returncode, 1, result.stdout + result.stderr)
        self.assertIn(needle, result.stdout)

    def test_the_docs_are_clean(self) -> None:
        result = run_check(ROOT)
        self.assertEqual(result.returncode, 0, result.stdout + result.stderr)
        # and so is the unchanged scratch copy, so each failure below is its plant's
        self.assertEqual(run_check(self.copy).returncode, 0)

    def test_a_temporary_folder_fails(self) -> None:
        result = self.plant("```\ncargo run -- bench --out /tmp/bench-1\n```")
        self.assert_fails(result, "machine path `/tmp/`")

    def test_a_home_directory_fails_in_a_crate_readme(self) -> None:
        result = self.plant("Models in `/home/someone/models`.", "crates/calibration/FORMAT.md")
        self.assert_fails(result, "crates/calibration/FORMAT.md")

    def test_a_link_to_a_missing_file_fails(self) -> None:
        result = self.plant("See [the tables](TABLES.md#whole-bench).")
        self.assert_fails(result, "link to a missing file `TABLES.md`")

    def test_a_missing_backticked_path_fails(self) -> None:
        result = self.plant("The grader is in `crates/sim/src/no_such_file.rs:12`.", "README.md")
        self.assert_fails(result, "`crates/sim/src/no_such_file.rs` does not exist")

    def test_a_stale_module_path_fails(self) -> None:
        result = self.plant("Episodes run through `tg_app::pipeline::bench_episode`.")
        self.assert_fails(result, "stale API path `tg_app::pipeline::bench_episode`")

    def test_a_stale_item_fails(self) -> None:
        result = self.plant("The floor is `tg_app::oracle::NoSuchOracle`.")
        self.assert_fails(result, "`NoSuchOracle` is not defined or re-exported")

    def test_the_command_line_crate_fails(self) -> None:
        result = self.plant("`tactile_grasp::oracle::OracleBias`")
        self.assert_fails(result, "stale API path `tactile_grasp::oracle::OracleBias`")

    def test_a_file_outside_the_repository_fails(self) -> None:
        self.assert_fails(self.plant("As NOTES item 11 says."), "outside the repository")
        self.assert_fails(self.plant("`shared/reference/peers.md`"), "outside the repository")

    def test_a_resolvable_path_passes(self) -> None:
        # a re-exported item, a method after it, and a public module's item
        result = self.plant(
            "`tg_controller::TactileController::step`, `tg_calibration::limits`, "
            "`tg_app::oracle::OracleBias`, and a link to [the README](../README.md)."
        )
        self.assertEqual(result.returncode, 0, result.stdout)


if __name__ == "__main__":
    unittest.main(verbosity=1)
