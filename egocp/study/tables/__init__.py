"""The study's three tables, each a group-by over the anchor table (``results/anchors.parquet``):

- :mod:`egocp.study.tables.gap`: Table 1, the coverage gap within each participant, its
  regions and quartile coverages;
- :mod:`egocp.study.tables.scores`: Table 2, the geodesic against the Euclidean scores, and
  the scores' anatomy;
- :mod:`egocp.study.tables.adaptive`: Table 3, every adaptive method's regions across
  participants and the table over them;
- :mod:`egocp.study.tables.common`: the notes and selections they share.

The protocol they follow (splits, horizons, the k-frame guard) is :mod:`egocp.study.protocol`.
"""
