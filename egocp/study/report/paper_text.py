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


def _counts(verdicts: pd.DataFrame) -> tuple[int, int, int, int]:
    """Cells that hold, show no difference and invert, and all cells."""
    c = verdicts["verdict"].value_counts()
    return int(c.get("holds", 0)), int(c.get("no difference", 0)), int(c.get("inverts", 0)), len(verdicts)


def finding_sentences(results_dir, alpha: float = 0.1) -> dict:
    """The verdicts the abstract and the reported-vs-reproduced section state, each counted
    from the cells' 95% intervals (:mod:`egocp.study.findings`).

    Returns
    -------
    dict
        ``EgoGapVerdict`` (Table 1: the coverage of the frames above the calibration frames'
        displacement quartile against the target), ``EgoGeoVerdict`` (Table 2: the mean
        camera step of the geodesic score's top quartile over the raw-vector score's),
        ``EgoAdaptiveVerdict`` (Table 3: the Bridge's own-score Q4 coverage minus standard
        CP's on the same frames, const-vel, every split and k) and ``EgoShiftSentence`` (why
        standard CP's coverage depends on the calibration participant, k = 10) and
        ``EgoRealRanks`` (the sigma methods on the real trajectories: the best learned causal
        sigma against the speed baseline and the leaky ablation against it), text;
        ``"n/a"`` where the run has no such table or no intervals.
    """
    from egocp.study.findings import adaptive_verdicts, gap_verdicts, geo_verdicts, shift_sentence

    results = Path(results_dir)
    out = {"EgoGapVerdict": "n/a", "EgoGeoVerdict": "n/a", "EgoAdaptiveVerdict": "n/a", "EgoShiftSentence": "n/a",
           "EgoRealRanks": "this run found no real trajectories, so it has no real-data row"}
    gap = _read(results / "gap.csv")
    if gap is not None and "q4c_displacement_lo" in gap:
        h, nd, inv, n = _counts(gap_verdicts(gap, alpha))
        out["EgoGapVerdict"] = (
            f"one threshold under-covers the test frames above the calibration frames' displacement quartile "
            f"(the 95% interval of their coverage below {1 - alpha:g}) in {h} of {n} within-participant cells, "
            f"cannot be told from the target in {nd} and over-covers them in {inv}")
    geo = _read(results / "geo_vs_euclidean.csv")
    if geo is not None and "geodesic_displacement_ratio_lo" in geo:
        v = geo_verdicts(geo)
        if len(v):
            h, nd, inv, n = _counts(v)
            out["EgoGeoVerdict"] = (
                f"the geodesic score's top quartile moves faster than the raw-vector score's (the 95% interval of "
                f"the ratio of their mean camera steps above 1) in {h} of {n} cross-participant cells, cannot be "
                f"told apart in {nd} and moves slower in {inv} (ratios {v.estimate.min():.2f}-{v.estimate.max():.2f}; "
                f"the paper: 2-3)")
    adaptive = _read(results / "adaptive.csv")
    if adaptive is not None and "vs_std_q4_own_lo" in adaptive:
        v = adaptive_verdicts(adaptive[adaptive["predictor"] == "const-vel"], "bridge", "q4_own")
        if len(v):
            h, nd, inv, n = _counts(v)
            out["EgoAdaptiveVerdict"] = (
                f"the Bridge raises the Q4 coverage of standard CP on the same test frames (the paired 95% interval "
                f"of the difference above 0) in {h} of {n} const-vel cells, makes no difference in {nd} and lowers "
                f"it in {inv}")
    real = _read(results / "adaptive_sigma_ranks_real.csv")
    if real is not None and len(real) and "vs_baseline_lo" in real:
        out["EgoRealRanks"] = _real_sentence(real)
    shift = _read(results / "adaptive_shift.csv")
    if shift is not None and len(shift):
        k = 10 if (shift["k"] == 10).any() else int(shift["k"].min())
        said = [shift_sentence(shift, split, "const-vel", k, alpha) for split in dict.fromkeys(shift["split"])]
        said = [t for t in said if t]
        if said:
            out["EgoShiftSentence"] = f"At $k={k}$ (const-vel): " + " ".join(said)
    return out


def _real_sentence(real: pd.DataFrame) -> str:
    """The real-data row in one sentence: per (sequence, training, k) cell, the best learned
    causal sigma (chosen on the calibration rows) against ``speed`` and the leaky ablation
    against the best causal one, each counted from its paired interval."""
    from egocp.study.findings import verdict

    best = real[real["method"] == real["best_causal"]]
    leak = real[real["method"] == "leaky-loglinear"]
    n = len(best)
    above = sum(verdict(lo, hi, 0.0, holds_below=False) == "holds" for lo, hi in zip(best.vs_baseline_lo, best.vs_baseline_hi))
    below = sum(verdict(lo, hi, 0.0, holds_below=False) == "inverts" for lo, hi in zip(best.vs_baseline_lo, best.vs_baseline_hi))
    leak_above = sum(verdict(lo, hi, 0.0, holds_below=False) == "holds"
                     for lo, hi in zip(leak.vs_best_causal_lo, leak.vs_best_causal_hi))
    sequences = ", ".join(dict.fromkeys(real["sequence"].astype(str))) if "sequence" in real else "the real sequences"
    return (f"on the real trajectories ({sequences}; const-vel, metres), the best learned causal sigma, chosen on the "
            f"calibration frames, ranks the held-out scores above the speed baseline in {above} of {n} cells and below "
            f"it in {below} (paired 95% intervals; rho from {best.spearman.min():.2f} to {best.spearman.max():.2f}), and the "
            f"leaky ablation ranks above the best causal sigma in {leak_above} of {len(leak)}")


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
        EgoBalancedRotBound, EgoOverlapBalanced, EgoTransferLimitation`` and the verdicts of
        :func:`finding_sentences` (text, LaTeX).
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
    out.update(finding_sentences(results, float(run.get("alpha", 0.1))))
    return out
