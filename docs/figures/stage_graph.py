"""Draw the study's stage graph from its registry: writes docs/figures/stage_graph.svg.

    python docs/figures/stage_graph.py [OUTPUT.svg]

Every box is a stage registered in egocp/study/run/stages/*.py (coloured by the module that
registers it; its second line names the in-memory products it ``provides``), every arrow one
name of a stage's ``after`` (:func:`egocp.study.run.graph.edges`), drawn from the stage it
needs to the stage that needs it. Each arrow's SVG element has the id ``edge--<before>--<stage>``
and each box ``stage--<name>``, so that tests/test_docs.py can check that the drawing shows the
registry's edges and nothing else. The layout is a small layered (Sugiyama) one: a stage's
column is the longest path to it, pulled right towards the stages that need it; long arrows
pass through the columns between on rows of their own; rows are ordered by barycentres.
The output is deterministic (no date, a fixed hash salt, text kept as text).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Patch  # noqa: E402
from matplotlib.path import Path as MPath  # noqa: E402

OUT = Path(__file__).resolve().with_suffix(".svg")
sys.path.insert(0, str(OUT.parents[2]))   # this checkout's egocp, whatever is installed

from egocp.study.run import graph, registry  # noqa: E402
SEP = "--"   # stage names hold single hyphens only (checked below)


def layers(names: list, edges: list) -> dict:
    """``{stage: column}``: the longest path from a stage without ``after``, then each stage
    moved right up to one column before the first stage that needs it."""
    col = {}
    for n in names:   # registration order is a topological order
        col[n] = max((col[a] + 1 for a, b in edges if b == n), default=0)
    for n in reversed(names):
        later = [col[b] for a, b in edges if a == n]
        if later:
            col[n] = max(col[n], min(later) - 1)
    return col


def ordered_rows(names: list, edges: list, col: dict):
    """Rows of every column (stages and the waypoints of long arrows), ordered by barycentres,
    and each arrow's chain of points ``[before, waypoints..., stage]``."""
    chains, succ, pred = {}, {}, {}
    for a, b in edges:
        chain = [a] + [f"{a}{SEP}{b}@{c}" for c in range(col[a] + 1, col[b])] + [b]
        chains[(a, b)] = chain
        for u, v in zip(chain, chain[1:]):
            succ.setdefault(u, []).append(v)
            pred.setdefault(v, []).append(u)
    level = dict(col)
    for chain in chains.values():
        for p in chain[1:-1]:
            level[p] = int(p.rsplit("@", 1)[1])
    rows = [[] for _ in range(max(level.values()) + 1)]
    for n in names:
        rows[col[n]].append(n)
    for p in sorted(set(level) - set(names)):
        rows[level[p]].append(p)
    for _ in range(8):   # sweeps: right, then left
        for sweep, nbrs in ((range(1, len(rows)), pred), (range(len(rows) - 2, -1, -1), succ)):
            for c in sweep:
                ref = {v: i for i, v in enumerate(rows[c - 1 if nbrs is pred else c + 1])}
                here = {v: i for i, v in enumerate(rows[c])}

                def bary(v, ref=ref, here=here, nbrs=nbrs):
                    near = [ref[u] for u in nbrs.get(v, []) if u in ref]
                    return (sum(near) / len(near) if near else here[v], here[v])

                rows[c].sort(key=bary)
    return rows, chains


def draw(out: Path = OUT) -> Path:
    stages = registry.STAGES
    names = [s.name for s in graph.plan()]
    edges = graph.edges()
    assert all(SEP not in n and "@" not in n for n in names), names
    col = layers(names, edges)
    rows, chains = ordered_rows(names, edges, col)
    height = max(len(r) for r in rows)
    dx, dy, w, h = 2.75, 1.0, 2.05, 0.62
    pos = {v: (c * dx, ((len(r) - 1) / 2 - i) * dy) for c, r in enumerate(rows) for i, v in enumerate(r)}

    modules = list(dict.fromkeys(s.run.__module__ for s in stages.values()))
    palette = ["#dbe9f6", "#fde0c5", "#d9f0d3", "#f2d7ee", "#fff3b0", "#e0e0e0", "#cfe8e4", "#f6d5d5"]
    colour = {m: palette[i % len(palette)] for i, m in enumerate(modules)}

    plt.rcParams.update({"svg.hashsalt": "egocp-stage-graph", "svg.fonttype": "none", "font.family": "DejaVu Sans"})
    fig, ax = plt.subplots(figsize=(len(rows) * dx * 0.78, height * dy * 0.95 + 1.3))
    for (a, b), chain in chains.items():
        pts = [pos[p] for p in chain]
        pts[0] = (pts[0][0] + w / 2, pts[0][1])
        pts[-1] = (pts[-1][0] - w / 2, pts[-1][1])
        verts, codes = [pts[0]], [MPath.MOVETO]
        for (x0, y0), (x1, y1) in zip(pts, pts[1:]):   # a smooth S-bend between columns
            xm = (x0 + x1) / 2
            verts += [(xm, y0), (xm, y1), (x1, y1)]
            codes += [MPath.CURVE4] * 3
        arrow = FancyArrowPatch(path=MPath(verts, codes), arrowstyle="-|>,head_length=5,head_width=2.6",
                                color="#555555", lw=1.0, zorder=1, shrinkA=0, shrinkB=1)
        arrow.set_gid(f"edge{SEP}{a}{SEP}{b}")
        ax.add_patch(arrow)
    for n in names:
        s = stages[n]
        x, y = pos[n]
        box = FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.02,rounding_size=0.08",
                             fc=colour[s.run.__module__], ec="#333333", lw=0.9, zorder=2)
        box.set_gid(f"stage{SEP}{n}")
        ax.add_patch(box)
        sub = ("provides " + ", ".join(s.provides)) if s.provides else ("runs every time" if s.always else "")
        ax.text(x, y + (0.09 if sub else 0), n, ha="center", va="center", fontsize=10, fontweight="bold", zorder=3)
        if sub:
            ax.text(x, y - 0.17, sub, ha="center", va="center", fontsize=6, style="italic", zorder=3)
    handles = [Patch(fc=colour[m], ec="#333333", label=m.replace("egocp.study.run.stages.", "stages/") + ".py")
               for m in modules]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=len(modules), fontsize=7.5,
              frameon=False, title="registered in egocp/study/run/", title_fontsize=7.5)
    xs = [p[0] for p in pos.values()]
    ys = [p[1] for p in pos.values()]
    ax.set_xlim(min(xs) - w / 2 - 0.1, max(xs) + w / 2 + 0.1)
    ax.set_ylim(min(ys) - h / 2 - 0.1, max(ys) + h / 2 + 0.1)
    ax.set_aspect("equal")
    ax.axis("off")
    svg = out.suffix == ".svg"   # another suffix (.png) for a look at it
    fig.savefig(out, bbox_inches="tight", dpi=150, metadata={"Date": None} if svg else None)
    plt.close(fig)
    return out


if __name__ == "__main__":
    print(draw(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT))
