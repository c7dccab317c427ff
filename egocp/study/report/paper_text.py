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
    if not len(best):
        return ""
    met = int(best.meets.sum())
    picked = ", ".join(f"{m} in {n}" for m, n in best["method"].value_counts(sort=False).items())
    who = (f"the recommended causal method (picked per cell by its $\\sigma$'s rank on the calibration frames, the "
           f"headline's pick: {picked} of {len(best)} cells)")
    if met == len(best):
        return f"{who[0].upper()}{who[1:]} met the transfer targets in all {len(best)} split and horizon cells."
    worst = best.loc[best.shortfall.idxmax()]
    return (f"$\\sigma$ did not transfer across participants everywhere: {who} met the transfer "
            f"targets in {met} of {len(best)} split and horizon cells, the worst being {worst.split}, $k={worst.k}$ "
            f"({worst.method}: coverage {worst.coverage:.3f}, lowest calibration-edged displacement quartile "
            f"{worst.q_min:.3f}, mean radius {worst.radius_ratio:.2f} times standard CP's).")


def _counts(verdicts: pd.DataFrame, unit: str) -> str:
    """The three-outcome counts of a verdict table (:func:`egocp.study.findings.count_sentence`),
    with LaTeX's plus-minus."""
    from egocp.study.findings import count_sentence

    return count_sentence(verdicts, unit=unit).replace("±", "$\\pm$")


def _span(values) -> str:
    v = pd.Series(values, dtype=float).dropna()
    return "n/a" if v.empty else f"{v.min():.2f}-{v.max():.2f}"


def finding_sentences(results_dir, alpha: float = 0.1) -> dict:
    """The verdicts the abstract and the reported-vs-reproduced section state, each a count of
    cells tested on their bootstrap standard errors (normal approximation), Holm-corrected
    over the family, with three outcomes (:mod:`egocp.study.findings`).

    Returns
    -------
    dict
        ``EgoGapVerdict`` (Table 1: the coverage of the frames above the calibration frames'
        displacement quartile below the target minus the margin, and how many cells show at
        least half the paper's gap), ``EgoGeoVerdict`` (Table 2: the mean camera step of the
        geodesic score's top quartile over the raw-vector score's and over the chordal
        score's, one family each), ``EgoAdaptiveVerdict`` (Table 3: the Bridge's coverage of
        the top calibration-edged displacement quartile minus standard CP's on the same frames
        and resamples, const-vel, every split and k, with both methods' overall coverage beside
        it) and ``EgoShiftSentence`` (why standard CP's coverage depends on the calibration
        participant, k = 10) and ``EgoRealRanks`` (the sigma methods on the real trajectories:
        the recommended causal sigma, the trained picks against the speed baseline and the
        leaky ablation against it), text; ``"n/a"`` where the run has no such table or no standard errors.
        Then :data:`egocp.study.pages.where_it_holds.WHERE_MACROS`
        (:func:`~egocp.study.pages.where_it_holds.where_it_holds_from`:
        where each finding holds on the synthetic world and on real motion, and which method
        to pick for forecasting and for tracking), each a sentence whatever tables exist.
    """
    from egocp.study.findings import HALF_GAP_Q4, MARGIN, adaptive_verdicts, gap_verdicts, geo_verdicts, shift_sentence

    results = Path(results_dir)
    out = {"EgoGapVerdict": "n/a", "EgoGeoVerdict": "n/a", "EgoAdaptiveVerdict": "n/a", "EgoShiftSentence": "n/a",
           "EgoRealRanks": "this run found no real trajectories, so it has no real-data row"}
    target = 1 - alpha
    gap = _read(results / "gap.csv")
    if gap is not None and "q4c_displacement_se" in gap:
        v, half = gap_verdicts(gap, alpha), gap_verdicts(gap, alpha, line=HALF_GAP_Q4)
        out["EgoGapVerdict"] = (
            f"one threshold under-covers the test frames above the calibration frames' displacement quartile by "
            f"more than {MARGIN:g} (their coverage below {target - MARGIN:g}; equivalent: within {MARGIN:g} of "
            f"{target:g}): it {_counts(v, 'within-participant cells')}; the gap is at least half the paper's "
            f"(coverage below {HALF_GAP_Q4:g}, Holm) in {int((half.verdict == 'holds').sum())} of {len(half)} "
            f"(point estimates at or below {HALF_GAP_Q4:g} in {int((half.estimate <= HALF_GAP_Q4).sum())})")
    geo = _read(results / "geo_vs_euclidean.csv")
    if geo is not None and "geodesic_displacement_ratio_se" in geo:
        said = []
        for kind, name in (("vector", "raw-vector"), ("chordal", "chordal")):
            v = geo_verdicts(geo, against=(kind,))
            if len(v):
                said.append(f"against the {name} score it {_counts(v, 'cross-participant cells')} (ratios "
                            f"{_span(v.estimate)})")
        if said:
            out["EgoGeoVerdict"] = (
                f"the geodesic score's top quartile moves faster than the other score's (the ratio of their mean "
                f"camera steps above 1; equivalent: within 1 $\\pm$ {MARGIN:g}; the paper: 2-3): " + "; ".join(said))
    effect = _read(results / "adaptive_effect.csv")
    if effect is not None and "difference_se" in effect:
        v = adaptive_verdicts(effect[effect["predictor"] == "const-vel"], "bridge", "Q4")
        if len(v):
            out["EgoAdaptiveVerdict"] = (
                f"the Bridge raises standard CP's coverage of the test frames above the calibration participant's "
                f"displacement quartile (the paired difference above 0, calibration and test resampled together; "
                f"equivalent: within {MARGIN:g} of 0): it {_counts(v, 'const-vel cells')}; overall coverage "
                f"{_span(v.coverage)} with the Bridge, {_span(v.reference_coverage)} with standard CP")
    real = _read(results / "adaptive_sigma_ranks_real.csv")
    if real is not None and len(real) and "vs_baseline_se" in real:
        out["EgoRealRanks"] = _real_sentence(real)
    shift = _read(results / "adaptive_shift.csv")
    if shift is not None and len(shift):
        k = 10 if (shift["k"] == 10).any() else int(shift["k"].min())
        said = [shift_sentence(shift, split, "const-vel", k, alpha) for split in dict.fromkeys(shift["split"])]
        said = [t for t in said if t]
        if said:
            out["EgoShiftSentence"] = (f"At $k={k}$ (const-vel): " + " ".join(said)).replace("±", "$\\pm$")
    from egocp.study.pages.where_it_holds import WHERE_MACROS, where_it_holds_from

    where = where_it_holds_from(results, alpha)
    out.update({WHERE_MACROS[key]: text.replace("±", "$\\pm$") for key, text in where.items()})
    return out


def _real_sentence(real: pd.DataFrame) -> str:
    """The real-data row in one sentence: per (sequence, training, k) cell, the recommended
    causal sigma (:func:`egocp.study.methods.recommended_method`, on the calibration rows), how
    often it is ``speed`` itself, the trained picks against ``speed`` and the leaky ablation
    against the recommended one, each a Holm family of paired differences tested on their
    bootstrap standard errors (:func:`egocp.study.findings.paired_verdicts`)."""
    from egocp.study.findings import paired_verdicts

    from egocp.study.uncertainty import RANK_BASELINE

    keys = [c for c in ("sequence", "split", "training", "predictor", "k") if c in real]
    chosen = real[real["method"] == real["best_causal"]]
    best = chosen[chosen["method"] != RANK_BASELINE]
    leak = real[real["method"] == "leaky-loglinear"]
    sequences = ", ".join(dict.fromkeys(real["sequence"].astype(str))) if "sequence" in real else "the real sequences"
    text = (f"on the real trajectories ({sequences}; const-vel, metres), the recommended causal sigma (picked on the "
            f"calibration frames by the study's one rule) is the {RANK_BASELINE} baseline itself in "
            f"{len(chosen) - len(best)} of {len(chosen)} cells")
    if len(best):
        text += (f"; where it is a trained sigma, it ranks the held-out scores above the {RANK_BASELINE} baseline "
                 f"(rho from {best.spearman.min():.2f} to {best.spearman.max():.2f}): it "
                 f"{_counts(paired_verdicts(best, 'vs_baseline', keys), 'cells')}")
    if len(leak):
        text += (f"; the leaky ablation ranks above the recommended sigma: it "
                 f"{_counts(paired_verdicts(leak, 'vs_best_causal', keys), 'cells')}")
    return text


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
