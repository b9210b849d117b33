"""The defocused silhouette of the showcase: a 4x crop of the white sphere's edge against the blurred green wall
(docs/demo.png's DoF), from this checkout's `clfx demo` or from any demo picture, side by side.

    python -m tools.dof_crop -o docs/dof_silhouette.png --before old_demo.png --label-before 05f03d9

renders the showcase at 1280x720 with this checkout (or takes --after PNG), crops both pictures at the same
place, and writes them side by side (before left). It also prints the largest step between neighbouring
pixels along the sphere's lower silhouette (8-bit levels): a hard, pixel-stepped edge jumps by most of the
contrast between sphere and floor in one pixel; an edge blurred by the sphere's 4-5 px CoC by a fraction."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

#: the crop (y0, y1, x0, x1) of a 1280x720 showcase: the white sphere against the green wall and the floor
CROP = (280, 460, 670, 850)
#: where the steps are measured: the sphere's lower silhouette over the floor and its reflections
EDGE = (370, 450, 720, 850)


def _read(path: str) -> np.ndarray:
    from clfx.io import read_image_file

    part = read_image_file(path).parts[0]
    return np.stack([part.channels[c] for c in ("R", "G", "B")], -1).astype(np.float32)


def render(size: str = "1280x720") -> np.ndarray:
    """This checkout's showcase (`clfx demo`, 8-bit display picture) as float RGB."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo.png"
        r = subprocess.run([sys.executable, "-m", "clfx.cli", "-q", "demo", "--size", size, "-o", str(out)],
                           capture_output=True, text=True)
        if r.returncode:
            raise SystemExit(f"dof_crop: clfx demo failed: {r.stderr.strip().splitlines()[-1:]}")
        return _read(str(out))


def largest_step(img: np.ndarray) -> float:
    """The largest difference between neighbouring pixels (any channel, 8-bit levels) in EDGE."""
    y0, y1, x0, x1 = EDGE
    r = img[y0:y1, x0:x1].astype(np.float64)
    return 255.0 * max(np.abs(np.diff(r, axis=0)).max(), np.abs(np.diff(r, axis=1)).max())


def crop(img: np.ndarray, zoom: int = 3) -> np.ndarray:
    y0, y1, x0, x1 = CROP
    c = img[y0:y1, x0:x1]
    return np.repeat(np.repeat(c, zoom, 0), zoom, 1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-o", "--output", required=True, help="the side-by-side PNG")
    ap.add_argument("--before", required=True, help="a 1280x720 showcase picture to compare with (e.g. an old docs/demo.png)")
    ap.add_argument("--after", default=None, help="another picture instead of rendering this checkout's")
    ap.add_argument("--label-before", default="before")
    ap.add_argument("--label-after", default="after")
    a = ap.parse_args(argv)
    from clfx.io import write_image

    before = _read(a.before)
    after = _read(a.after) if a.after else render()
    if before.shape[:2] != (720, 1280) or after.shape[:2] != (720, 1280):
        raise SystemExit("dof_crop: both pictures must be 1280x720 showcases")
    gap = np.ones((crop(before).shape[0], 8, 3), np.float32)
    side = np.concatenate([crop(before), gap, crop(after)], axis=1)
    write_image(a.output, np.concatenate([side, np.ones(side.shape[:2] + (1,), np.float32)], -1), 8)
    print(f"largest step between neighbouring pixels at the sphere's lower silhouette: {a.label_before} "
          f"{largest_step(before):.0f}, {a.label_after} {largest_step(after):.0f} (8-bit levels); wrote {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
