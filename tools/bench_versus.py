"""The High chain of this checkout against an earlier commit, side by side in one run (docs/benchmarks.md).

    python -m tools.bench_versus --base 05f03d9 --sizes 720p,1080p --rounds 3 --runs 10

checks the base commit out into a temporary git worktree, then alternates, round by round, a fresh process of
each tree that times `tools.bench.bench_chain` of its own code (the High chain on the demo G-buffer, device
time per pass from profiling events, the median of --runs) on the same device. It prints, per size and pass,
the median over the rounds of each tree's median, and the ratio base / this checkout (> 1: this checkout is
faster). Ratios within one run, never absolute times: the two trees share the machine's state. --json writes
every round."""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_CHILD = """
import json, sys
sys.path.insert(0, sys.argv[1])
from clfx.device import Runtime
from tools.bench import bench_chain
rt = Runtime.create(sys.argv[2] or None)
out = {"device": rt.info.short(), "sizes": {}}
for spec in sys.argv[4].split(","):
    name, w, h = spec.split(":")
    r = bench_chain(rt, name, int(w), int(h), int(sys.argv[3]))
    out["sizes"][name] = {"chain": r["chain_ms_median"],
                          "passes": {row["pass"]: row["device_ms_median"] for row in r["rows"]}}
print("BENCH " + json.dumps(out))
"""


def _run(tree: Path, device: str | None, runs: int, sizes: str) -> dict:
    rest = os.environ.get("PYTHONPATH", "")
    env = dict(os.environ, PYTHONPATH=str(tree) + (os.pathsep + rest if rest else ""))
    r = subprocess.run([sys.executable, "-c", _CHILD, str(tree), device or "", str(runs), sizes], cwd=tree, env=env,
                       capture_output=True, text=True, timeout=3600)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("BENCH ")), None)
    if r.returncode or line is None:
        raise SystemExit(f"bench_versus: the run in {tree} failed: {r.stderr.strip().splitlines()[-3:]}")
    return json.loads(line[6:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="05f03d9", help="the commit to compare with")
    ap.add_argument("--sizes", default="720p", help="comma list of 720p,1080p,4k or WxH")
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds (each a fresh process per tree)")
    ap.add_argument("--runs", type=int, default=10, help="timed runs of the chain per process (median)")
    ap.add_argument("--device", default=None, help="OpenCL device selector (both trees)")
    ap.add_argument("--base-tree", default=None,
                    help="an existing copy of the base commit's files (e.g. from git archive) instead of a worktree")
    ap.add_argument("--json", default=None, help="also write every round as JSON")
    a = ap.parse_args(argv)
    from tools.bench import SIZES

    specs = []
    for s in a.sizes.split(","):
        w, h = SIZES[s] if s in SIZES else (int(v) for v in s.lower().split("x"))
        specs.append(f"{s}:{w}:{h}")
    sizes = ",".join(specs)
    rounds: dict[str, list[dict]] = {"base": [], "head": []}
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(a.base_tree).resolve() if a.base_tree else Path(tmp) / "base"
        if not a.base_tree:
            r = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(base), a.base],
                               capture_output=True, text=True)
            if r.returncode:
                raise SystemExit(f"bench_versus: cannot check out {a.base}: {r.stderr.strip()}")
        try:
            for k in range(a.rounds):
                order = (("base", base), ("head", ROOT)) if k % 2 == 0 else (("head", ROOT), ("base", base))
                for label, tree in order:
                    rounds[label].append(_run(tree, a.device, a.runs, sizes))
                    print(f"round {k + 1}/{a.rounds} {label}: " + ", ".join(
                        f"{n} {v['chain']:.1f} ms" for n, v in rounds[label][-1]["sizes"].items()), flush=True)
        finally:
            if not a.base_tree:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                               capture_output=True)
    device = rounds["head"][0]["device"]
    print(f"\nHigh chain, {a.base} vs this checkout on {device}: median over {a.rounds} alternated rounds of each "
          f"process's median of {a.runs} runs (device ms)")
    for name in rounds["head"][0]["sizes"]:
        med = {lab: {} for lab in rounds}
        for lab, rs in rounds.items():
            passes = set().union(*(r["sizes"][name]["passes"] for r in rs))
            for p in passes:
                med[lab][p] = statistics.median(r["sizes"][name]["passes"].get(p, 0.0) for r in rs)
            med[lab]["chain"] = statistics.median(r["sizes"][name]["chain"] for r in rs)
        print(f"{'size':7s} {'pass':24s} {a.base:>10s} {'now':>10s} {'ratio':>8s}")
        for p in [*sorted((set(med["base"]) | set(med["head"])) - {"chain"}), "chain"]:
            b, h = med["base"].get(p), med["head"].get(p)
            ratio = f"{b / h:8.1f}x" if b and h else ""
            print(f"{name:7s} {p:24s} {'' if b is None else f'{b:10.2f}':>10s} {'' if h is None else f'{h:10.2f}':>10s} {ratio}")
    if a.json:
        Path(a.json).write_text(json.dumps({"base": a.base, "device": device, "rounds": rounds}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
