"""Sentences of the write-up whose truth depends on the run, chosen from its results.

``paper/main.tex`` states what ran (the Stage 1 backbone, MonoDepth2's depth source), what
the paper's score weights do to the regions and whether sigma transferred, through LaTeX
macros; :func:`run_sentences` computes them from ``results/`` and ``run.json`` so that the
abstract and the limitations never claim a DINOv2-Bridge where image statistics ran.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

__all__ = ["run_sentences", "bridge_name", "depth_source"]

_BRIDGE = {"dinov2-vits14": "DINOv2-Bridge", "disk": "DISK-Bridge (DISK descriptors, not DINOv2)",
           "image-stats": "image-statistics Bridge (handcrafted statistics, not DINOv2)"}


def bridge_name(backbone: str) -> str:
    """What the abstract calls the Bridge of the backbone that ran."""
    if backbone.startswith("dinov2"):
        return "DINOv2-Bridge" if backbone == "dinov2-vits14" else f"{backbone} Bridge"
    return _BRIDGE.get(backbone, f"{backbone} Bridge")


def depth_source(backends) -> str:
    """Where MonoDepth2's depth came from, from the backend names that ran."""
    names = set(backends)
    if not any(b.startswith("monodepth2") for b in names):
        return "nowhere: MonoDepth2 did not run"
    if any(b.endswith("simulated-depth") for b in names):
        return ("simulated depth (the renderer's depth map degraded as a monocular network's would be), "
                "not the MonoDepth2 network")
    if any(b.endswith("exact-depth") for b in names):
        return "the renderer's exact depth, not the MonoDepth2 network"
    return "the MonoDepth2 network"


def _backbone_sentence(backbone: str, quality: pd.DataFrame | None) -> str:
    rho = ""
    if quality is not None and backbone in set(quality.backbone):
        r = quality.set_index("backbone").loc[backbone]
        rho = (f" On participants it never saw, its $\\sigma$ ranked the realised scores with Spearman "
               f"$\\rho={r.rho_score:.2f}$ (the kinematic model's: ${r.rho_kinematic:.2f}$).")
    if backbone.startswith("dinov2"):
        return f"Stage 1 used DINOv2 ({backbone}) embeddings, as the paper does.{rho}"
    if backbone == "disk":
        return ("DINOv2 weights were not on the machine, so Stage 1 used DISK's pretrained descriptors pooled over "
                "the frame (the LightGlue checkpoint): a learned image model, but one trained for matching, not "
                f"DINOv2.{rho}")
    return ("Neither DINOv2 nor DISK weights were on the machine, so Stage 1 used handcrafted image statistics, "
            f"which weakens the Bridge.{rho}")


def _transfer_sentence(transfer: pd.DataFrame | None) -> str:
    if transfer is None or not len(transfer):
        return ""
    from egocp.study.transfer import best_causal

    best = best_causal(transfer)
    met = int(best.meets.sum())
    if met == len(best):
        return f"A causal $\\sigma$ met the transfer targets in all {len(best)} split and horizon cells."
    worst = best.loc[best.shortfall.idxmax()]
    return (f"$\\sigma$ did not transfer across participants everywhere: the best causal method met the transfer "
            f"targets in {met} of {len(best)} split and horizon cells, the worst being {worst.split}, $k={worst.k}$ "
            f"({worst.method}: coverage {worst.coverage:.3f}, lowest $\\sigma$ quartile {worst.q_min:.3f}, mean radius "
            f"{worst.radius_ratio:.2f} times standard CP's).")


def _read(path: Path) -> pd.DataFrame | None:
    return pd.read_csv(path) if path.is_file() else None


def run_sentences(results_dir, run: dict) -> dict:
    """The run-dependent macros of ``paper/main.tex``.

    Parameters
    ----------
    results_dir : str or Path
        The run's ``results/`` (``geo_vs_euclidean.csv``, ``geo_overlap.csv``,
        ``stage1_quality.csv``, ``adaptive_transfer.csv``; each optional).
    run : dict
        ``results/run.json``.

    Returns
    -------
    dict
        ``EgoBridgeName, EgoBackboneLimitation, EgoDepthSource, EgoRotShare,
        EgoBalancedRotBound, EgoOverlapBalanced, EgoTransferLimitation`` (text, LaTeX).
    """
    results = Path(results_dir)
    backbone = str(run.get("backbone", {}).get("backbone", "image-stats"))
    backends = [b.strip() for p in run.get("predictors", {}).values() for b in str(p.get("backend", "")).split(",")]
    geo, anatomy = _read(results / "geo_vs_euclidean.csv"), _read(results / "geo_overlap.csv")
    out = {"EgoBridgeName": bridge_name(backbone),
           "EgoBackboneLimitation": _backbone_sentence(backbone, _read(results / "stage1_quality.csv")),
           "EgoDepthSource": depth_source(backends),
           "EgoTransferLimitation": _transfer_sentence(_read(results / "adaptive_transfer.csv")),
           "EgoRotShare": "n/a", "EgoBalancedRotBound": "n/a", "EgoOverlapBalanced": "n/a"}
    if anatomy is not None and len(anatomy):
        share = float(anatomy.rot_share_median.max())
        mantissa, exponent = f"{share:.1e}".split("e")
        out["EgoRotShare"] = f"${mantissa}\\times10^{{{int(exponent)}}}$"
    if geo is not None and "radius_deg" in geo and (geo.score == "balanced").any():
        bal = geo[geo.score == "balanced"].dropna(subset=["radius_deg"])
        if len(bal):
            out["EgoBalancedRotBound"] = f"{bal.radius_deg.min():.1f}--{bal.radius_deg.max():.1f}$^\\circ$"
            out["EgoOverlapBalanced"] = (f"{bal.overlap_with_geodesic.min():.2f}--"
                                         f"{bal.overlap_with_geodesic.max():.2f}")
    return out
