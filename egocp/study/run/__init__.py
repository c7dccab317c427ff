"""Running the study: the stage graph (:mod:`~egocp.study.run.graph`, the registry
:mod:`~egocp.study.run.registry` and the stages :mod:`~egocp.study.run.stages`), the run record
(:mod:`~egocp.study.run.record`), options and profiles (:mod:`~egocp.study.run.options`,
:mod:`~egocp.study.run.profiles`), the data and prediction helpers the stages call
(:mod:`~egocp.study.run.pipeline`), the adaptive stage's work (:mod:`~egocp.study.run.adaptive`),
the papermill runner (:mod:`~egocp.study.run.runner`), the site (:mod:`~egocp.study.run.site`,
:mod:`~egocp.study.run.static_site`) and ``egocp reproduce`` (:mod:`~egocp.study.run.reproduce`)."""
