"""Which of clfx's files a setting's value passes through, from its flag to the kernel argument.

    python tools/setting_walk.py [--flag --ssao-radius] [--value 0.77] [-- extra clfx demo args]

Runs ``clfx demo`` (64x36, SSAO on) in this process with the flag set to an unusual value and traces every
Python function of clfx that holds the value - as an argument, a local, a return value, or one level inside a
dict, list, tuple or a settings object's field - then the kernel whose argument it becomes. A file that only
passes the whole settings object on (the job, the batch runner) does not hold the value and is not listed.
Prints the files in the order the value first reached them.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

try:
    from clfx.config.fields import Validated
except ImportError:  # an older tree (before clfx/config/), for a before/after walk: PYTHONPATH=OLD python tools/...
    from clfx.settings import _Validated as Validated

ROOT = Path(__file__).resolve().parent.parent


def _holds(obj, value: float, text: str, depth: int = 0) -> bool:
    """Whether ``obj`` is the value (a float, a float32, its text, ``KEY=TEXT``) or holds it within 4 levels of
    containers and plain objects - but not inside a settings table: the whole settings object passed on is not
    the value."""
    if isinstance(obj, bool) or obj is None:
        return False
    if isinstance(obj, (float, np.floating)):
        return abs(float(obj) - value) <= 1e-6 * abs(value)
    if isinstance(obj, str):
        return obj == text or obj.endswith("=" + text)
    if isinstance(obj, np.ndarray):  # a kernel argument's bytes (a float, a float4 ...)
        return obj.dtype.kind == "f" and obj.size <= 16 and bool(np.any(np.abs(obj - value) <= 1e-6 * abs(value)))
    if depth >= 4 or isinstance(obj, (Validated, type)):
        return False
    if isinstance(obj, dict):
        return any(_holds(v, value, text, depth + 1) for v in list(obj.values())[:64])
    if isinstance(obj, (list, tuple)):
        return any(_holds(v, value, text, depth + 1) for v in obj[:64])
    attrs = getattr(obj, "__dict__", None)
    if isinstance(attrs, dict) and type(obj).__module__.startswith("clfx"):
        return any(_holds(v, value, text, depth + 1) for v in list(attrs.values())[:64])
    return False


def walk(flag: str = "--ssao-radius", text: str = "0.77", extra: tuple[str, ...] = ()) -> dict[str, list[str]]:
    """{clfx file: the functions that held the value} in the order the value first reached each file, for
    ``clfx demo --plain --ssao FLAG TEXT`` at 64x36 (run in this process)."""
    value, pkg = float(text), str(ROOT / "clfx")
    seen: dict[str, list[str]] = {}

    def tracer(frame, event, arg):
        path = frame.f_code.co_filename
        if not path.startswith(pkg):
            return None
        if event in ("return", "call"):
            hit = any(_holds(v, value, text) for v in frame.f_locals.values())
            if event == "return":
                hit = hit or _holds(arg, value, text)
            rel = os.path.relpath(path, ROOT)
            if hit and frame.f_code.co_name not in seen.setdefault(rel, []):
                seen[rel].append(frame.f_code.co_name)
        return tracer

    from clfx.cli import cli

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "walk.png")
        old = sys.gettrace()
        sys.settrace(tracer)
        try:
            cli.main(["demo", "--plain", "--ssao", flag, text, "--size", "64x36", "-o", out, *extra],
                     standalone_mode=False)
        finally:
            sys.settrace(old)
    return {rel: names for rel, names in seen.items() if names}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flag", default="--ssao-radius")
    ap.add_argument("--value", default="0.77")
    ap.add_argument("extra", nargs="*")
    args = ap.parse_args(argv)
    seen = walk(args.flag, args.value, tuple(args.extra))
    for k, (rel, names) in enumerate(seen.items(), 1):
        print(f"{k:2d}. {rel}: {', '.join(names[:6])}{' ...' if len(names) > 6 else ''}")
    print(f"{len(seen) + 1:2d}. the kernel's .cl (the argument it receives)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
