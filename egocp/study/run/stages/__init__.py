"""The study's stages, registered in dependency order (:mod:`egocp.study.run.registry`; run by
:mod:`egocp.study.run.graph`).

============================  ==================================================================
stage                         what it makes
============================  ==================================================================
``models``                    the LightGlue weights (installed where absent) and the Stage-1 backbone
``data``                      the synthetic kitchens (generated where missing) or an EPIC-Fields root
``predictions``               every predictor through the cache; ``results/anchors.parquet``
``world``                     how the synthetic world meets its targets (``run.json``)
``real-estimator``            ``results/real_tum_resplits.csv`` (TUM fr1/xyz RGBD-SLAM)
``real-ranks``                ``results/adaptive_sigma_ranks_real.csv`` and its quartiles
``real-motion``               ``results/real_motion_coverage.csv``, ``paper/tables/table_real_motion.tex``
``world-motion``              ``results/world_motion.csv``, ``paper/tables/table_world_motion.tex``
``adaptive``                  the difficulty models and every method's regions, Table 3's CSVs
``table1``                    ``results/gap*.csv``, ``paper/tables/table1_gap.tex``
``table2``                    ``results/geo_*.csv``, ``paper/tables/table2_geo_vs_euclidean.tex``
``table3``                    ``paper/tables/table3_*.tex``, the sigma quartiles, the paper comparison
``report``                    ``results/reported_vs_reproduced.csv``, ``paper/tables/numbers.tex``
``figures``                   the paper's and the front page's figures under ``paper/figures``
``notebooks``                 the executed notebooks under ``results/notebooks`` (the site's pages)
``site``                      the front page's texts and the site (Quarto, else static HTML)
``paper``                     ``paper/main.pdf`` where ``latexmk`` is installed
============================  ==================================================================
"""

from egocp.study.run.stages import inputs, real, real_motion, world_motion, adaptive, tables, figures, outputs  # noqa: F401  (registration order)
