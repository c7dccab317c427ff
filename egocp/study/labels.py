"""How the study names things in tables, figures and text (below the pages and the report,
which both use them)."""

__all__ = ["PREDICTOR_LABELS", "SCORE_LABELS", "BACKEND_QUALIFIERS", "predictor_label"]

#: How predictors are named in tables (unknown names are shown as they are).
PREDICTOR_LABELS = {"const-vel": "Const-vel", "lightglue": "LightGlue", "sift": "SIFT",
                    "monodepth2": "MonoDepth2"}

#: How scores are named in tables.
SCORE_LABELS = {"geodesic": "Geodesic", "balanced": "Geodesic, balanced", "chordal": "Chordal",
                "vector": "Raw vector"}

#: What a backend adds to its predictor's name, so that no table passes off a stand-in as the
#: real thing (MonoDepth2's network against the synthetic world's simulated depth).
BACKEND_QUALIFIERS = {"simulated-depth": "simulated depth", "exact-depth": "renderer depth"}


def predictor_label(name: str, backends=()) -> str:
    """A predictor's name for tables and figures, qualified by what ran where that matters
    (``predictor_label("monodepth2", ["monodepth2-simulated-depth"])`` is
    ``"MonoDepth2 (simulated depth)"``)."""
    label = PREDICTOR_LABELS.get(name, name)
    quals = sorted({q for b in backends for key, q in BACKEND_QUALIFIERS.items() if key in str(b)})
    return f"{label} ({', '.join(quals)})" if quals else label
