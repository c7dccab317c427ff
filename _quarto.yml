# The study's website. papermill executes the notebooks (egocp reproduce writes them to
# results/notebooks/); Quarto only renders them, so execution is switched off here.
# `make site` (or the last step of `egocp reproduce`) runs `quarto render` where Quarto is on PATH.
# Written by egocp.study.run.site.write_site_config for the pages a run made: edit that, not this file.
project:
  type: website
  output-dir: _site
  render:
    - index.qmd
    - results/notebooks/index.ipynb
    - results/notebooks/00_data.ipynb
    - results/notebooks/01_gap.ipynb
    - results/notebooks/gap/P01.ipynb
    - results/notebooks/gap/P02.ipynb
    - results/notebooks/gap/P03.ipynb
    - results/notebooks/gap/P04.ipynb
    - results/notebooks/gap/P05.ipynb
    - results/notebooks/gap/P06.ipynb
    - results/notebooks/gap/P07.ipynb
    - results/notebooks/gap/P08.ipynb
    - results/notebooks/gap/P09.ipynb
    - results/notebooks/gap/P10.ipynb
    - results/notebooks/gap/P11.ipynb
    - results/notebooks/gap/P12.ipynb
    - results/notebooks/02_geo_vs_euclidean.ipynb
    - results/notebooks/03_adaptive.ipynb
website:
  title: 'egocp: conformal regions for egocentric camera poses'
  page-navigation: true
  navbar:
    left:
      - href: index.qmd
        text: Overview
      - href: results/notebooks/00_data.ipynb
        text: Data
      - href: results/notebooks/01_gap.ipynb
        text: Coverage gap
      - text: Participants
        menu:
          - href: results/notebooks/gap/P01.ipynb
            text: P01
          - href: results/notebooks/gap/P02.ipynb
            text: P02
          - href: results/notebooks/gap/P03.ipynb
            text: P03
          - href: results/notebooks/gap/P04.ipynb
            text: P04
          - href: results/notebooks/gap/P05.ipynb
            text: P05
          - href: results/notebooks/gap/P06.ipynb
            text: P06
          - href: results/notebooks/gap/P07.ipynb
            text: P07
          - href: results/notebooks/gap/P08.ipynb
            text: P08
          - href: results/notebooks/gap/P09.ipynb
            text: P09
          - href: results/notebooks/gap/P10.ipynb
            text: P10
          - href: results/notebooks/gap/P11.ipynb
            text: P11
          - href: results/notebooks/gap/P12.ipynb
            text: P12
      - href: results/notebooks/02_geo_vs_euclidean.ipynb
        text: Geodesic vs Euclidean
      - href: results/notebooks/03_adaptive.ipynb
        text: Adaptive CP
      - href: results/notebooks/index.ipynb
        text: The run
execute:
  enabled: false
format:
  html:
    toc: true
    code-fold: true
    code-summary: Show the code
    fig-cap-location: bottom
