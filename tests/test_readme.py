"""The README's measured tables come from data/results, and CI runs the README's test command."""

import os
import subprocess
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def test_readme_tables_match_results() -> None:
    res = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "readme_tables.py"), "--check"])
    assert res.returncode == 0, "README.md or notebooks/TEACHING.md differs from data/results/*.json: run python -m benchmarks.readme_tables"


def test_ci_runs_the_readme_test_command() -> None:
    ci = open(os.path.join(ROOT, ".ci", "run")).read()
    readme = open(os.path.join(ROOT, "README.md")).read()
    assert "<!-- test-command -->" in readme and "<!-- test-command -->" in ci
    assert "python -m pytest" in readme.split("<!-- test-command -->")[1].split("```")[1]
