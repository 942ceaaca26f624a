"""The project's own documentation (docs/*.md) and the code's citations of it agree: the tests the docs name
exist, and the sections, equations and rungs the code cites (by token, see README "Documentation") exist in the
pages. A renamed test, a renumbered section or a moved page then fails here instead of going stale quietly."""

import ast
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs")
PAGES = ("physics.md", "architecture.md", "verification.md")
TEST_CITATION = re.compile(r"\b(tests/test_\w+\.py)::(\w+(?:::\w+)?)")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
SOURCE_DIRS = ("warpcrack", "kernels", "tests", "examples", "benchmarks")
SOURCE_TYPES = (".py", ".sh", ".toml")
# what names a page in a citation: the token the code uses, or the page's file name
CITING = re.compile(r"\b(PHYSICS|ARCHITECTURE|VERIFICATION)\b|(physics|architecture|verification)\.md")
CITED_PAGE = {"PHYSICS": "physics.md", "ARCHITECTURE": "architecture.md", "VERIFICATION": "verification.md"}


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


def citing_files():
    """README, the pages, and the source files (this file excepted: its patterns would cite themselves)."""
    paths = [os.path.join(ROOT, "README.md")] + [os.path.join(DOCS, p) for p in PAGES]
    for folder in SOURCE_DIRS:
        for base, _, files in os.walk(os.path.join(ROOT, folder)):
            paths += [os.path.join(base, f) for f in sorted(files) if f.endswith(SOURCE_TYPES)]
    return [p for p in paths if os.path.abspath(p) != os.path.abspath(__file__)]


def citations():
    """(file, page, what) for every section, equation or rung cited after a page's token or file name: the text
    up to the next bracket, colon, semicolon, line end or citation, e.g. 'PHYSICS §1.8 step 3, E8' → §1.8, E8."""
    found = []
    for path in citing_files():
        text = read(path)
        matches = list(CITING.finditer(text))
        for m, nxt in zip(matches, matches[1:] + [None]):
            page = CITED_PAGE[m.group(1)] if m.group(1) else m.group(2) + ".md"
            window = text[m.end():nxt.start() if nxt else len(text)][:80]
            window = re.split(r"[)\]:;\n]", window, maxsplit=1)[0]
            where = os.path.relpath(path, ROOT)
            if page == "verification.md":
                for group in re.findall(r"rungs? (\d+(?:(?:–|, | and )\d+)*)", window):
                    found += [(where, page, f"rung {n}") for n in re.findall(r"\d+", group)]
            else:
                found += [(where, page, f"§{n}") for n in re.findall(r"§(\d+(?:\.\d+)?)", window)]
                found += [(where, page, f"§{n}") for n in re.findall(r"§\d+\.\d+–(\d+\.\d+)", window)]
                found += [(where, page, f"E{n}") for n in re.findall(r"\bE(\d+)\b", window)]
    return found


def page_anchors(page):
    """Sections ('§1', '§1.8'), equation labels ('E5') and rungs ('rung 13') a page defines."""
    text = read(os.path.join(DOCS, page))
    anchors = {f"§{n}" for n in re.findall(r"^## (\d+\.\d+) ", text, flags=re.M)}
    anchors |= {"§" + a.split(".")[0][1:] for a in anchors}
    anchors |= {f"E{n}" for n in re.findall(r"\(E(\d+)\)$", text, flags=re.M)}
    anchors |= {f"rung {n}" for n in re.findall(r"^\*\*(\d+)\. ", text, flags=re.M)}
    return anchors


def test_pages_define_what_the_code_cites():
    physics, architecture, verification = (page_anchors(p) for p in PAGES)
    assert {f"E{k}" for k in range(1, 11)} <= physics and {"§1.1", "§1.8", "§1.11"} <= physics
    assert {"§2.1", "§2.4"} <= architecture
    assert {f"rung {k}" for k in range(1, 27)} <= verification


def test_every_cited_section_equation_and_rung_exists():
    anchors = {p: page_anchors(p) for p in PAGES}
    found = citations()
    assert len(found) > 20
    missing = sorted({(where, page, what) for where, page, what in found if what not in anchors[page]})
    assert not missing, f"cited but not in docs/: {missing[:10]}"
