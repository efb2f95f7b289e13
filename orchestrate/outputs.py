"""Paths the command line writes to, checked when the arguments are parsed (before any work is done):
an `--out` folder, or a file with the suffixes its writer can produce. A bad one is the one-line
`smsi: error: COMMAND: argument --out: ...` instead of a traceback after a long computation.

    p.add_argument("--out", type=output_folder, ...)
    p.add_argument("--out", type=output_file(".ssv"), ...)
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path



def _writable_ancestor(path: Path) -> None:
    """The nearest existing ancestor of `path` must be a folder we may write into (to create the rest)."""
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{path}: cannot write into {parent}")


def _checked(check):
    """An OSError while looking at the path (a name too long, a folder we may not enter) is the
    argument's error too: argparse calls these types outside the CLI's error handling."""
    def checked(text: str) -> Path:
        try:
            return check(text)
        except OSError as e:
            raise argparse.ArgumentTypeError(f"{text}: {e.strerror or e}") from None
    checked.__name__ = check.__name__
    return checked


def _dangling(path: Path) -> None:
    if path.is_symlink() and not path.exists():
        raise argparse.ArgumentTypeError(f"{path} is a link to nothing ({os.readlink(path)})")


@_checked
def output_folder(text: str) -> Path:
    """A folder to write results into: existing, or creatable; never an existing file."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path (give the folder to write into)")
    path = Path(text)
    _dangling(path)
    if path.exists():
        if not path.is_dir():
            raise argparse.ArgumentTypeError(f"{path} is a file, not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"cannot write into {path}")
        return path
    _writable_ancestor(path)
    return path


def output_file(*suffixes: str, allowed=None):
    """An argparse type: a file to write, ending in one of `suffixes` (case-insensitive; or in one of
    `allowed()`, looked up when first needed), not a folder."""
    def check(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError("an empty path")
        path = Path(text)
        ends = suffixes or (allowed() if allowed else ())
        if ends and path.suffix.lower() not in ends:
            raise argparse.ArgumentTypeError(f"{path}: must end in {' or '.join(ends)}")
        _dangling(path)
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{path} is a folder, not a file")
        _writable_ancestor(path)
        return path
    check.__name__ = "output file"                    # argparse names the type in some messages
    return _checked(check)


def plot_suffixes() -> tuple[str, ...]:
    """What matplotlib can write a figure as here (.png, .pdf, .svg, .jpg, .eps, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase
    return tuple(sorted(f".{k}" for k in FigureCanvasBase.get_supported_filetypes()))


def replace_atomically(tmp: Path, path: Path) -> None:
    """os.replace(tmp, path), removing `tmp` when it fails (no half-written file left beside `path`)."""
    try:
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
