"""The project's own documentation (docs/*.md) cites tests and pages that exist: a renamed test or a moved page
breaks a citation, and this file then fails instead of the docs quietly going stale."""

import ast
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs")
PAGES = ("physics.md", "architecture.md", "verification.md")
TEST_CITATION = re.compile(r"\b(tests/test_\w+\.py)::(\w+(?:::\w+)?)")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def read(path):
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def defined_tests(path):
    """Names a pytest node id can take in a test file: module-level functions and ``Class::method``."""
    names = set()
    for node in ast.parse(read(path)).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            names.add(node.name)
        elif isinstance(node, ast.ClassDef):
            names.update(f"{node.name}::{item.name}" for item in node.body
                         if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)))
    return names


def cited_tests():
    cited = set()
    for page in PAGES + ("../README.md",):
        cited.update(TEST_CITATION.findall(read(os.path.join(DOCS, page))))
    return sorted(cited)


def test_every_page_exists_and_the_readme_links_it():
    readme = read(os.path.join(ROOT, "README.md"))
    for page in PAGES:
        assert os.path.isfile(os.path.join(DOCS, page)), page
        assert f"docs/{page}" in readme, f"README.md does not link docs/{page}"


def test_verification_page_cites_tests():
    assert len(cited_tests()) > 40


@pytest.mark.parametrize("path,name", cited_tests())
def test_cited_test_exists(path, name):
    """Every ``tests/test_x.py::name`` in the docs (and the README) is a test defined in that file."""
    full = os.path.join(ROOT, path)
    assert os.path.isfile(full), f"{path} (cited in docs/) does not exist"
    assert name in defined_tests(full), f"{path}::{name} is cited in docs/ but not defined in {path}"


@pytest.mark.parametrize("page", PAGES)
def test_relative_links_resolve(page):
    """Links between the pages, and to files of the repository, point at files that exist."""
    for target in LINK.findall(read(os.path.join(DOCS, page))):
        if "://" in target:
            continue
        assert os.path.exists(os.path.normpath(os.path.join(DOCS, target))), f"{page} links {target}"
