"""The study's writers: tables as CSV and LaTeX (:mod:`egocp.study.report.writers`) and the
run-dependent sentences and macros of the paper (:mod:`egocp.study.report.paper_text`)."""
