"""Submit a clfx shot to OpenCue with PyOutline: one layer, one frame per task chunk of ``CHUNK`` frames.

OpenCue replaces ``#FRAME_START#`` and ``#FRAME_END#`` with each chunk's first and last frame, so every task
runs the plain ``clfx process`` CLI on its own range. Paths must be on storage every render node sees.

    python examples/farm/opencue_submit.py /shows/x/shot010/gbuf/shot.%04d.exr /shows/x/shot010/post/shot.%04d.exr \
        1001-1100 --show x --shot shot010 -- --preset blender --camera /shows/x/shot010/cam.json --ssao --dof
"""
from __future__ import annotations

import argparse
import getpass
import sys

CHUNK = 10  # frames a task: each task opens its device and binds its plan once


def build(src: str, out: str, frames: str, extra: list[str], show: str, shot: str, chunk: int = CHUNK):
    import outline
    import outline.modules.shell

    ol = outline.Outline(f"{shot}_clfx", shot=shot, show=show, user=getpass.getuser())
    cmd = ["clfx", "process", src, "-o", out, *extra, "--frames", "#FRAME_START#-#FRAME_END#"]
    ol.add_layer(outline.modules.shell.Shell("clfx", command=cmd, range=frames, chunk=chunk, threads=1))
    return ol


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("src")
    ap.add_argument("out")
    ap.add_argument("frames", help="e.g. 1001-1100")
    ap.add_argument("--show", required=True)
    ap.add_argument("--shot", required=True)
    ap.add_argument("--chunk", type=int, default=CHUNK)
    ap.add_argument("extra", nargs=argparse.REMAINDER, help="more clfx process arguments, after --")
    a = ap.parse_args(argv)
    extra = a.extra[1:] if a.extra[:1] == ["--"] else a.extra
    import outline.cuerun

    outline.cuerun.launch(build(a.src, a.out, a.frames, extra, a.show, a.shot, a.chunk), use_pycuerun=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
