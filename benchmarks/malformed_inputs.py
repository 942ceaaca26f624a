"""The malformed inputs of ``tests/test_malformed_inputs.py`` and the message each one gets.

Runs every case of that module's ``CASES`` list (the one list; the test asserts on it, this script shows it) and
prints a table: input → exception type (or warning) → the first ~160 characters of its message. A case that raises
nothing and warns nothing is listed as SILENT, one that raises another type than the test expects as UNEXPECTED;
the script exits with status 1 if there is any.

    python benchmarks/malformed_inputs.py
    python benchmarks/malformed_inputs.py --markdown malformed_inputs.md
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import sys
import tempfile
import warnings

ROOT = pathlib.Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests" / "test_malformed_inputs.py"
WIDTH = 160  # characters of each message shown


def load_cases() -> list:
    spec = importlib.util.spec_from_file_location("malformed_input_cases", TESTS)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module.CASES


def outcome(case) -> tuple[str, str, bool]:
    """(what it gave: exception type / 'UserWarning (warning)' / 'SILENT', the message, as the test expects)."""
    with tempfile.TemporaryDirectory() as folder, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        kwargs = {"tmp_path": pathlib.Path(folder)} if "tmp_path" in case.run.__code__.co_varnames else {}
        try:
            case.run(**kwargs)
        except Exception as exc:  # noqa: BLE001 - every exception is what this script reports
            return type(exc).__name__, str(exc), (not case.warning) and isinstance(exc, case.error)
    ours = [w for w in caught if issubclass(w.category, case.error)] if case.warning else []
    if ours:
        return f"{ours[0].category.__name__} (warning)", str(ours[0].message), True
    if caught:
        return f"{caught[0].category.__name__} (warning)", str(caught[0].message), False
    return "SILENT", "", False


def shorten(text: str, width: int = WIDTH) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 1] + "…"


def _cell(text: str) -> str:
    """Text for a Markdown table cell (a '|' would end the cell)."""
    return text.replace("|", "\\|")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", metavar="PATH", help="also write the table as Markdown to PATH")
    args = parser.parse_args(argv)

    import warp as wp

    wp.config.log_level = 30
    wp.config.quiet = True
    rows = []
    for k, case in enumerate(load_cases(), 1):
        kind, message, expected = outcome(case)
        rows.append((k, case.name, kind if expected else f"UNEXPECTED {kind}", shorten(message)))
    name_width = max(len(r[1]) for r in rows)
    kind_width = max(len(r[2]) for r in rows)
    for k, name, kind, message in rows:
        print(f"{k:>3}  {name:<{name_width}}  {kind:<{kind_width}}  {message}")
    bad = [r for r in rows if r[2].startswith(("SILENT", "UNEXPECTED"))]
    warned = sum("(warning)" in r[2] for r in rows)
    summary = (f"{len(rows)} malformed inputs: {len(rows) - warned - len(bad)} errors, {warned} warnings, "
               f"{len(bad)} silent or unexpected.")
    print(summary)
    if args.markdown:
        lines = ["| # | input | exception | message (first %d characters) |" % WIDTH, "|---|---|---|---|"]
        lines += [f"| {k} | {name} | `{kind}` | {_cell(message)} |" for k, name, kind, message in rows]
        pathlib.Path(args.markdown).write_text("\n".join(lines + ["", summary, ""]), encoding="utf-8")
        print(f"wrote {args.markdown}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
