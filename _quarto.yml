# Quarto renders the notebooks that papermill has already executed; it never executes them.
project:
  type: website
  output-dir: _site

website:
  title: "egocp: conformal regions for egocentric camera poses"
  navbar:
    left:
      - href: index.qmd
        text: Overview

execute:
  enabled: false

format:
  html:
    toc: true
    code-fold: true
