"""Running the study: profiles (:mod:`~egocp.study.run.profiles`), the stages from data to
tables (:mod:`~egocp.study.run.pipeline`), the papermill runner (:mod:`~egocp.study.run.runner`),
the site (:mod:`~egocp.study.run.site`, :mod:`~egocp.study.run.static_site`) and
``egocp reproduce`` (:mod:`~egocp.study.run.reproduce`)."""
