"""What the example scripts in ``examples/`` share: their command line, the Warp device they run on, and their
report (the numbers printed one per line and written as JSON).

Every example reads the same way (the template of Warp's own examples)::

    def main(argv=None):
        p = example.parser(__doc__, out="runs/bar_impact")
        p.add_argument("--nx", type=int, default=None)        # the example's own flags
        args = p.parse_args(argv)
        with example.on_device(args.device):
            numbers = run(...)
        example.print_numbers(numbers, width=28)
        example.write_json(numbers, args.json)
        return numbers

Like ``warpcrack.cli`` this is front-end code: it prints, the library does not.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging

__all__ = ["parser", "on_device", "print_numbers", "write_json"]


def parser(doc: str, *, out: str | None = None, out_help: str = "output directory", device: bool = True,
           quick_help: str | None = None) -> argparse.ArgumentParser:
    """The example's argument parser: its docstring as the description, ``--device`` (default cpu), ``--quick``,
    ``--out`` (default ``out``) and ``--json``; the example adds its own flags.

    Args:
        doc: The example's module docstring.
        out: Default output directory (None: none unless given).
        out_help: Help text of ``--out``.
        device: Whether the example takes ``--device``.
        quick_help: Help text of ``--quick``.
    """
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    if device:
        p.add_argument("--device", default="cpu", help="Warp device: cpu or cuda:0")
    p.add_argument("--quick", action="store_true", help=quick_help)
    p.add_argument("--out", default=out, help=out_help)
    p.add_argument("--json", default=None, help="write the numbers to this JSON file")
    return p


@contextlib.contextmanager
def on_device(device: str):
    """Warp's messages at warnings only, and ``device`` the default device inside (``wp.ScopedDevice``)."""
    import warp as wp

    wp.config.log_level = logging.WARNING
    with wp.ScopedDevice(device):
        yield


def print_numbers(numbers: dict, keys=None, *, width: int = 26, fmt: str = ".6g") -> None:
    """``key value`` lines, the keys padded to ``width``, the values in ``fmt``; ``keys`` (default all) in order."""
    for key in numbers if keys is None else keys:
        print(f"{key:{width}s} {numbers[key]:{fmt}}")


def write_json(data, path: str | None, *, default=None) -> None:
    """Write ``data`` to ``path`` as indented JSON (nothing when ``path`` is None)."""
    if path:
        with open(path, "w") as fh:
            json.dump(data, fh, indent=2, default=default)
