"""The book plumbing: run sizes and headless execution of notebooks."""

import nbformat
import pytest

from ddpgfd_core.book import execute_notebooks, notebook_paths, run_size


def test_run_size(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DDPGFD_SIZE", raising=False)
    assert run_size() == "class"
    monkeypatch.setenv("DDPGFD_SIZE", "quick")
    assert run_size() == "quick"
    monkeypatch.setenv("DDPGFD_SIZE", "huge")
    with pytest.raises(ValueError, match="DDPGFD_SIZE='huge' is not a run size"):
        run_size()


def test_headless_execution_reports_ok_and_errors(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    good = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import os; print(os.environ['DDPGFD_SIZE'])")])
    bad = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("1 / 0")])
    nbformat.write(good, tmp_path / "00_good.ipynb")
    nbformat.write(bad, tmp_path / "01_bad.ipynb")
    monkeypatch.setenv("DDPGFD_SIZE", "class")
    paths = notebook_paths(str(tmp_path))
    assert [p.split("/")[-1] for p in paths] == ["00_good.ipynb", "01_bad.ipynb"]
    results = execute_notebooks(paths, out_dir=str(tmp_path / "out"), size="quick")
    assert results[0]["status"] == "ok" and results[1]["status"].startswith("error")
    executed = nbformat.read(tmp_path / "out" / "00_good.ipynb", as_version=4)
    assert executed.cells[0].outputs[0]["text"].strip() == "quick"
