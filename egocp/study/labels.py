"""How the study names things in tables, figures and text (below the pages and the report,
which both use them)."""

__all__ = ["PREDICTOR_LABELS", "SCORE_LABELS"]

#: How predictors are named in tables (unknown names are shown as they are).
PREDICTOR_LABELS = {"const-vel": "Const-vel", "lightglue": "LightGlue", "sift": "SIFT",
                    "monodepth2": "MonoDepth2"}

#: How scores are named in tables.
SCORE_LABELS = {"geodesic": "Geodesic", "balanced": "Geodesic, balanced", "chordal": "Chordal",
                "vector": "Raw vector"}
