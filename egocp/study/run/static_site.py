"""The study's website without Quarto: static HTML pages from the executed notebooks.

Quarto renders the site where it is installed (``make site``). Where it is not, this module
builds the same pages from the same ``_quarto.yml``: every page of its render list becomes
``_site/<page>.html`` with the navbar of the configuration, the notebooks' code hidden and
their figures embedded (nbconvert writes image outputs as data URIs), so the folder opens in
any browser without a server. ``index.qmd`` is Markdown with Quarto's ``include`` shortcode,
which is resolved here; no other Quarto syntax is used by the project's pages.

``python -m egocp.study.run.static_site [PROJECT]`` builds it.
"""

from __future__ import annotations

import html
import os
import re
import sys
from pathlib import Path

import yaml

from egocp._io import atomic_write_text

__all__ = ["build_static_site", "html_path"]

_INCLUDE = re.compile(r"\{\{<\s*include\s+(\S+)\s*>\}\}")
_FRONT = re.compile(r"\A---\s*\n(.*?)\n---\s*\n", re.S)
_LOCAL_LINK = re.compile(r'(href=")(?![a-z]+:|#|/)([^"#]+?)\.(ipynb|qmd)(#[^"]*)?"')

#: Marks the page once loaded: ``<body data-broken-images="N">`` counts images that did not
#: decode (a headless browser's dump of the page then shows whether every figure is there).
_CHECK = ("<script>window.addEventListener('load',function(){document.body.dataset.brokenImages="
          "Array.prototype.filter.call(document.images,function(i){return !i.complete||i.naturalWidth===0;})"
          ".length;});</script>")

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 0; color: #222; }
nav { background: #2c3e50; padding: 0.4em 1em; position: sticky; top: 0; z-index: 10; }
nav a, nav summary { color: #fff; text-decoration: none; margin-right: 1.2em; cursor: pointer; }
nav .site-title { font-weight: bold; }
nav details { display: inline-block; position: relative; }
nav details div { position: absolute; background: #2c3e50; padding: 0.4em; }
nav details div a { display: block; margin: 0.2em 0; }
main { max-width: 1100px; margin: 1.5em auto; padding: 0 1em; }
img { max-width: 100%; }
table { border-collapse: collapse; font-size: 0.85em; }
td, th { border: 1px solid #ccc; padding: 0.2em 0.5em; }
pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; }
"""


def html_path(page: str) -> str:
    """The site path of a page of the render list (``results/notebooks/00_data.ipynb`` ->
    ``results/notebooks/00_data.html``)."""
    return str(Path(page).with_suffix(".html"))


def _relative(target: str, page: str) -> str:
    return os.path.relpath(html_path(target), Path(html_path(page)).parent).replace(os.sep, "/")


def _navbar(items: list, title: str, page: str) -> str:
    parts = [f'<a class="site-title" href="{_relative("index.qmd", page)}">{html.escape(title)}</a>']
    for item in items:
        if "menu" in item:
            links = "".join(f'<a href="{_relative(m["href"], page)}">{html.escape(m["text"])}</a>' for m in item["menu"])
            parts.append(f"<details><summary>{html.escape(item['text'])}</summary><div>{links}</div></details>")
        else:
            parts.append(f'<a href="{_relative(item["href"], page)}">{html.escape(item["text"])}</a>')
    return "<nav>" + "".join(parts) + "</nav>"


def _notebook_body(path: Path) -> tuple[str, str]:
    """``(title, body html)`` of an executed notebook, code hidden, images embedded."""
    import nbformat
    from nbconvert import HTMLExporter

    nb = nbformat.read(path, as_version=4)
    exporter = HTMLExporter(template_name="basic", exclude_input=True, exclude_input_prompt=True,
                            exclude_output_prompt=True)
    body, _ = exporter.from_notebook_node(nb)
    title = path.stem
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            m = re.search(r"^#\s+(.+)$", cell.source, re.M)
            if m:
                title = m.group(1).strip()
                break
    return title, body


def _qmd_body(path: Path, project: Path) -> tuple[str, str]:
    """``(title, body html)`` of a Quarto Markdown page (front matter, ``include``)."""
    import mistune

    text = path.read_text(encoding="utf-8")
    meta = {}
    m = _FRONT.match(text)
    if m:
        meta = yaml.safe_load(m.group(1)) or {}
        text = text[m.end():]

    def include(match):
        inc = project / match.group(1)
        return inc.read_text(encoding="utf-8") if inc.is_file() else f"*(missing: {match.group(1)})*"

    text = _INCLUDE.sub(include, text)
    title = str(meta.get("title", path.stem))
    head = f"<h1>{html.escape(title)}</h1>" + (f"<p><em>{html.escape(str(meta['subtitle']))}</em></p>"
                                                if meta.get("subtitle") else "")
    return title, head + _embed_images(mistune.html(text), path.parent)


def build_static_site(project, out=None) -> list:
    """Build the site of ``project``'s ``_quarto.yml`` as static HTML.

    Parameters
    ----------
    project : str or Path
        The project folder (``_quarto.yml``, ``index.qmd``, ``results/notebooks/``).
    out : str or Path, optional
        Output folder; default the configuration's ``output-dir`` (``_site``).

    Returns
    -------
    list of Path
        The pages written, in render order.

    Raises
    ------
    FileNotFoundError
        Naming the configuration or the first page of its render list that is missing.
    """
    project = Path(project).resolve()
    config_path = project / "_quarto.yml"
    if not config_path.is_file():
        raise FileNotFoundError(f"{config_path}: no site configuration (run `egocp reproduce` first)")
    config = yaml.safe_load(config_path.read_text(encoding="utf-8"))
    out = Path(out) if out is not None else project / config["project"].get("output-dir", "_site")
    render = list(config["project"]["render"])
    missing = [p for p in render if not (project / p).is_file()]
    if missing:
        raise FileNotFoundError(f"{project / missing[0]}: a page of {config_path} is missing "
                                f"({len(missing)} in all; run `egocp reproduce` first)")
    site_title = config["website"]["title"]
    navbar = config["website"]["navbar"]["left"]
    written = []
    for page in render:
        src = project / page
        title, body = _qmd_body(src, project) if src.suffix == ".qmd" else _notebook_body(src)
        # links between pages point at their HTML, relative to the page that holds them
        base = Path(page).parent

        def relink(m, base=base, page=page):
            target = (base / f"{m.group(2)}.{m.group(3)}").as_posix()
            return f'{m.group(1)}{_relative(os.path.normpath(target), page)}{m.group(4) or ""}"'

        body = _LOCAL_LINK.sub(relink, body)
        doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
               f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
               f"<title>{html.escape(title)} - {html.escape(site_title)}</title><style>{_STYLE}</style></head>"
               f"<body>{_navbar(navbar, site_title, page)}<main>{body}</main>{_CHECK}</body></html>\n")
        target = out / html_path(page)
        atomic_write_text(target, doc)
        written.append(target)
    return written


_LOCAL_IMAGE = re.compile(r'(<img[^>]*\ssrc=")((?![a-z]+:|/)[^"]+\.png)(")')


def _embed_images(body: str, folder: Path) -> str:
    """``body`` with each local PNG it links (the front page's headline figure, relative to
    ``folder``) embedded as a data URI, as the notebooks' figures are, so that every page
    stands alone; a missing file is left as it is (a broken image the page check reports)."""
    import base64

    def embed(m):
        path = folder / m.group(2)
        if not path.is_file():
            return m.group(0)
        return f"{m.group(1)}data:image/png;base64,{base64.b64encode(path.read_bytes()).decode()}{m.group(3)}"

    return _LOCAL_IMAGE.sub(embed, body)


def main(argv=None) -> int:
    """``python -m egocp.study.run.static_site [PROJECT]``: build the static site and say where it is."""
    argv = sys.argv[1:] if argv is None else argv
    project = Path(argv[0]) if argv else Path.cwd()
    try:
        pages = build_static_site(project)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"static site: {len(pages)} pages; open {pages[0]} in a browser")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
