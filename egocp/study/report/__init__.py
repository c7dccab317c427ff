"""The study's writers: atomic files (:mod:`egocp.study.report.files`: text, CSV, Parquet,
figures), LaTeX (:mod:`egocp.study.report.latex`: escaping, booktabs tables, the paper's macros),
the paper's Tables 1-3 (:mod:`egocp.study.report.paper_tables`) and the run-dependent sentences
and macros of the paper (:mod:`egocp.study.report.paper_text`)."""
