"""The study: the paper's three results reproduced on top of the :mod:`egocp` library.

Needs ``pip install 'egocp[study]'``. Imports point down the layers:

- the spine, :mod:`egocp.study.anchors`: one row per (participant, video, predictor, k,
  anchor), stored as ``results/anchors.parquet``;
- the protocol, :mod:`egocp.study.protocol` (participants, splits, horizons, strata, the
  k-frame guard), and the adaptive methods, :mod:`egocp.study.methods` (one class each);
- the tables, group-bys over the spine: :mod:`egocp.study.tables` (Tables 1-3 and the
  adaptive regions), :mod:`egocp.study.transfer`,
  :mod:`egocp.study.backbone_quality`, :mod:`egocp.study.world` (synthetic vs real
  motion), :mod:`egocp.study.dataset` (lengths, speeds, sharpness and registration gaps),
  :mod:`egocp.study.real_sigma` (the sigma methods on real trajectories) and
  :mod:`egocp.study.quartiles` (coverage per quartile, edges from test or calibration frames);
- the pages, :mod:`egocp.study.pages`: each page's figures and run-dependent sentences;
- the report, :mod:`egocp.study.report`: atomic CSV, Parquet and figure writers, LaTeX
  tables (Tables 1-3) and ``numbers.tex``;
- the run, :mod:`egocp.study.run`: the study as one graph of stages
  (:mod:`egocp.study.run.graph`, :mod:`egocp.study.run.stages`: data, predictions, the real-data
  checks, the adaptive stage, Tables 1-3, the paper's figures, notebooks, site and paper), the
  run record, profiles, the papermill runner, the site and
  :func:`egocp.study.run.reproduce.reproduce_study` (``egocp reproduce``);
  :mod:`egocp.study.notebook` is what every notebook calls to set itself up: it asks the graph
  for the stages a page reads, and the page only displays them.
"""

from egocp._extras import needs as _needs

# the study needs its extra: importing any of its modules without it says so in one line
_needs("pandas", "matplotlib", "tqdm", "yaml", "pyarrow", extra="study", what="egocp.study")

import warnings as _warnings

# The study runs in papermill kernels, which lack ipywidgets: tqdm's notebook bars then fall
# back to plain ones with this warning on stderr, where it would sit on every executed page.
_warnings.filterwarnings("ignore", message="IProgress not found")
