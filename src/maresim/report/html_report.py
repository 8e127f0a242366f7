"""A self-contained HTML report: one file, figures embedded as base64 PNG data URIs, inline CSS.

The page needs nothing but itself: no external style sheet, font, script or image, so it can be mailed,
archived or opened from a CI artefact as it is. A report is a title, a header (label and value pairs:
version, date, machine...), introductory paragraphs and :class:`Section` s, each with paragraphs,
:class:`Image` s and :class:`Table` s. Every text is escaped; nothing given is taken as markup.
"""

from __future__ import annotations

import base64
import dataclasses
import html
from collections.abc import Sequence
from pathlib import Path

from ..output_folder import write_atomic

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

STYLE = """
body { font-family: "DejaVu Sans", Helvetica, Arial, sans-serif; color: #1b1b1b; background: #fafafa;
       margin: 0; line-height: 1.45; }
main { max-width: 1140px; margin: 0 auto; padding: 1.2em 1.6em 3em; background: #fff; }
h1 { font-size: 1.7em; margin: 0.2em 0 0.4em; }
h2 { font-size: 1.35em; margin: 1.8em 0 0.5em; padding-top: 0.6em; border-top: 2px solid #d0d7de; }
p { margin: 0.5em 0; max-width: 60em; }
dl.header { display: grid; grid-template-columns: max-content 1fr; gap: 0.15em 1em; margin: 0.6em 0 1em;
            padding: 0.6em 0.9em; background: #f3f5f7; border: 1px solid #d0d7de; border-radius: 4px; }
dl.header dt { font-weight: bold; }
dl.header dd { margin: 0; }
nav ul { margin: 0.3em 0; padding-left: 1.4em; }
figure { margin: 1em 0; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid #e1e4e8; }
figcaption { font-size: 0.92em; color: #444; margin-top: 0.35em; max-width: 60em; }
table.figures { border-collapse: collapse; margin: 0.8em 0 0.4em; font-size: 0.95em; }
table.figures caption { caption-side: top; text-align: left; font-weight: bold; padding-bottom: 0.3em; }
table.figures th, table.figures td { border: 1px solid #c8ced6; padding: 0.25em 0.7em; }
table.figures thead th { background: #eef1f4; text-align: center; vertical-align: bottom; }
table.figures tbody th { text-align: left; font-weight: normal; }
table.figures td { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
p.note { font-size: 0.9em; color: #555; }
"""


@dataclasses.dataclass(frozen=True)
class Image:
    """A PNG figure with its alternative text and caption."""

    png: bytes
    alt: str
    caption: str = ""

    def __post_init__(self) -> None:
        if not self.png.startswith(PNG_SIGNATURE):
            raise ValueError(f"image {self.alt!r} is not a PNG")

    @classmethod
    def from_file(cls, path: Path, alt: str, caption: str = "") -> Image:
        return cls(Path(path).read_bytes(), alt, caption)


@dataclasses.dataclass(frozen=True)
class Table:
    """A table of text: a header row ``columns``, then ``rows``; the first cell of each row is its label."""

    caption: str
    columns: Sequence[str]
    rows: Sequence[Sequence[str]]
    note: str = ""

    def __post_init__(self) -> None:
        for row in self.rows:
            if len(row) != len(self.columns):
                raise ValueError(f"table {self.caption!r}: row {list(row)} has {len(row)} cells, "
                                 f"the header {len(self.columns)}")


@dataclasses.dataclass(frozen=True)
class Section:
    """One part of the report: a heading (``anchor`` is its id in the page), text, figures, tables."""

    anchor: str
    title: str
    paragraphs: Sequence[str] = ()
    images: Sequence[Image] = ()
    tables: Sequence[Table] = ()
    notes: Sequence[str] = ()


def png_data_uri(png: bytes) -> str:
    """``png`` as a ``data:image/png;base64,...`` URI."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _text(value: str) -> str:
    return html.escape(str(value), quote=True)


def _image(image: Image) -> str:
    caption = f"<figcaption>{_text(image.caption)}</figcaption>" if image.caption else ""
    return (f'<figure><img src="{png_data_uri(image.png)}" alt="{_text(image.alt)}">'
            f"{caption}</figure>")


def _table(table: Table) -> str:
    head = "".join(f'<th scope="col">{_text(column)}</th>' for column in table.columns)
    body = []
    for label, *cells in table.rows:
        body.append(f'<tr><th scope="row">{_text(label)}</th>' + "".join(f"<td>{_text(cell)}</td>" for cell in cells)
                    + "</tr>")
    note = f'<p class="note">{_text(table.note)}</p>' if table.note else ""
    return (f'<table class="figures"><caption>{_text(table.caption)}</caption><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table>{note}")


def _section(section: Section) -> str:
    parts = [f'<section id="{_text(section.anchor)}">', f"<h2>{_text(section.title)}</h2>"]
    parts += [f"<p>{_text(paragraph)}</p>" for paragraph in section.paragraphs]
    parts += [_image(image) for image in section.images]
    parts += [_table(table) for table in section.tables]
    parts += [f'<p class="note">{_text(note)}</p>' for note in section.notes]
    parts.append("</section>")
    return "\n".join(parts)


def render_html(title: str, header: Sequence[tuple[str, str]], intro: Sequence[str],
                sections: Sequence[Section]) -> str:
    """The whole page as a string: title, header list, a table of contents, then the sections."""
    anchors = [section.anchor for section in sections]
    if len(set(anchors)) != len(anchors):
        raise ValueError(f"section anchors must be unique: {anchors}")
    header_html = "".join(f"<dt>{_text(label)}</dt><dd>{_text(value)}</dd>" for label, value in header)
    contents = "".join(f'<li><a href="#{_text(section.anchor)}">{_text(section.title)}</a></li>'
                       for section in sections)
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_text(title)}</title>",
        f"<style>{STYLE}</style>",
        "</head>",
        "<body><main>",
        f"<h1>{_text(title)}</h1>",
        f'<dl class="header">{header_html}</dl>',
        *(f"<p>{_text(paragraph)}</p>" for paragraph in intro),
        f"<nav><strong>Contents</strong><ul>{contents}</ul></nav>",
        *(_section(section) for section in sections),
        "</main></body>",
        "</html>",
        "",
    ])


def write_html(path: Path, title: str, header: Sequence[tuple[str, str]], intro: Sequence[str],
               sections: Sequence[Section]) -> Path:
    """Write :func:`render_html`'s page to ``path`` (UTF-8, atomically, into an existing folder); the path."""
    page = render_html(title, header, intro, sections).encode("utf-8")
    return write_atomic(path, lambda file: file.write(page))


__all__ = ["Image", "Section", "Table", "png_data_uri", "render_html", "write_html"]
