"""The provenance of a benchmark row: which sb3_iq it imported, at which commit, and whether that checkout was modified."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import sb3_iq

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import provenance


def _repo(tmp_path: Path) -> Path:
    package = tmp_path / "checkout" / "sb3_iq"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    for args in (["init", "-q"], ["add", "."], ["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one"]):
        subprocess.run(["git", "-C", str(package.parent), *args], check=True)
    return package


def test_source_names_the_commit_and_whether_the_package_differs_from_it(tmp_path, monkeypatch):
    package = _repo(tmp_path)
    monkeypatch.setattr(sb3_iq, "__file__", str(package / "__init__.py"))
    head = subprocess.run(["git", "-C", str(package), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert provenance.source() == dict(path=str(package.resolve()), commit=head, modified=False)
    (package / "__init__.py").write_text("x = 1\n")
    assert provenance.source()["modified"] is True
    # files of the checkout outside the package do not count
    (package / "__init__.py").write_text("")
    (package.parent / "notes.txt").write_text("untracked")
    assert provenance.source()["modified"] is False


def test_source_outside_a_git_checkout_has_no_commit(tmp_path, monkeypatch):
    package = tmp_path / "site-packages" / "sb3_iq"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path))
    monkeypatch.setattr(sb3_iq, "__file__", str(package / "__init__.py"))
    assert provenance.source() == dict(path=str(package.resolve()), commit=None, modified=None)
