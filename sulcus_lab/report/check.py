"""A strict HTML check of the report pages, on the standard library's ``html.parser``.

``html.parser`` itself accepts anything; :class:`StrictChecker` adds the rules a page
of this project must keep (a subset of HTML5 that a browser cannot misread):

- ``<!DOCTYPE html>`` first; ``<html lang>``, ``<meta charset>``, a non-empty
  ``<title>``;
- only known HTML5 element names; every non-void element closed explicitly, in
  order (no implied end tags); void elements never closed;
- content models where a mistake shows: ``tr`` inside ``table``/``thead``/
  ``tbody``/``tfoot``; ``td``/``th`` inside ``tr``; ``li`` inside ``ul``/``ol``;
  ``dt``/``dd`` inside ``dl``; no block element inside ``p``; ``figcaption`` inside
  ``figure``;
- no attribute twice in a tag; ``id`` values unique; every ``href="#x"`` names an
  existing id; every ``img`` has ``alt``;
- nothing fetched from the network: no ``http:``, ``https:`` or ``//`` in ``src``
  or ``href`` of ``img``, ``script``, ``link``, ``iframe``, ``source`` (links a
  reader clicks, ``a href``, may point anywhere).

:func:`check_html` returns the problems (empty: valid) and the local files the page
links to, so a test can also check that they exist.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from html.parser import HTMLParser

VOID = frozenset(
    "area base br col embed hr img input link meta source track wbr".split()
)
KNOWN = VOID | frozenset(
    """a abbr address article aside b bdi bdo blockquote body button canvas caption
    cite code colgroup data datalist dd del details dfn dialog div dl dt em fieldset
    figcaption figure footer form h1 h2 h3 h4 h5 h6 head header hgroup html i iframe
    ins kbd label legend li main map mark menu meter nav noscript object ol optgroup
    option output p picture pre progress q rp rt ruby s samp script search section
    select slot small span strong style sub summary sup svg table tbody td template
    textarea tfoot th thead time title tr u ul var video""".split()
)
BLOCK = frozenset(
    """address article aside blockquote details dialog div dl fieldset figcaption
    figure footer form h1 h2 h3 h4 h5 h6 header hgroup hr main menu nav ol p pre
    section table ul""".split()
)
PARENTS = {
    "tr": {"table", "thead", "tbody", "tfoot"},
    "td": {"tr"},
    "th": {"tr"},
    "thead": {"table"},
    "tbody": {"table"},
    "tfoot": {"table"},
    "caption": {"table"},
    "li": {"ul", "ol", "menu"},
    "dt": {"dl", "div"},
    "dd": {"dl", "div"},
    "figcaption": {"figure"},
    "summary": {"details"},
}
_FETCHING = {"img", "script", "link", "iframe", "source", "video", "embed"}


@dataclass
class HTMLCheck:
    """What :func:`check_html` found."""

    problems: list[str] = field(default_factory=list)
    local_links: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


class StrictChecker(HTMLParser):
    """Collects rule violations while parsing (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.result = HTMLCheck()
        self.stack: list[str] = []
        self.ids: set[str] = set()
        self.fragments: list[tuple[str, int]] = []
        self.seen_doctype = False
        self.seen_anything = False
        self.charset = False
        self.title_text: list[str] = []
        self.in_title = False
        self.lang = False

    def _problem(self, message: str) -> None:
        line, col = self.getpos()
        self.result.problems.append(f"line {line}, column {col + 1}: {message}")

    # ----------------------------------------------------------------- callbacks
    def handle_decl(self, decl: str) -> None:
        if decl.strip().lower() != "doctype html":
            self._problem(f"declaration <!{decl}>; expected <!DOCTYPE html>")
        if self.seen_anything:
            self._problem("<!DOCTYPE html> must come first")
        self.seen_doctype = True
        self.seen_anything = True

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if not self.seen_doctype:
            self._problem(f"<{tag}> before <!DOCTYPE html>")
            self.seen_doctype = True
        self.seen_anything = True
        if tag not in KNOWN:
            self._problem(f"unknown element <{tag}>")
        names = [a for a, _ in attrs]
        for a in sorted({a for a in names if names.count(a) > 1}):
            self._problem(f"<{tag}> has attribute {a!r} twice")
        d = dict(attrs)
        self._check_parent(tag)
        if tag == "html":
            self.lang = bool(d.get("lang"))
        if tag == "meta" and "charset" in d:
            self.charset = (d["charset"] or "").lower() == "utf-8"
        if "id" in d:
            if d["id"] in self.ids:
                self._problem(f"id {d['id']!r} used twice")
            self.ids.add(d["id"] or "")
        if tag == "img" and "alt" not in d:
            self._problem("<img> without alt")
        for key in ("src", "href"):
            value = d.get(key)
            if value is None:
                continue
            remote = value.startswith(("http:", "https:", "//"))
            if remote and tag in _FETCHING:
                self._problem(f"<{tag} {key}={value!r}> fetches from the network")
            if tag == "a" and key == "href" and value.startswith("#"):
                self.fragments.append((value[1:], self.getpos()[0]))
            elif not remote and not value.startswith(("data:", "#", "mailto:")):
                self.result.local_links.append(value)
        if tag == "title":
            self.in_title = True
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]):
        if tag not in VOID:
            self._problem(f"<{tag} /> is not a void element; close it with </{tag}>")
        self.handle_starttag(tag, attrs)
        if tag not in VOID and self.stack and self.stack[-1] == tag:
            self.stack.pop()

    def handle_endtag(self, tag: str) -> None:
        if tag in VOID:
            self._problem(f"</{tag}>: a void element has no end tag")
            return
        if not self.stack:
            self._problem(f"</{tag}> with no open element")
            return
        if self.stack[-1] != tag:
            self._problem(
                f"</{tag}> closes <{self.stack[-1]}> (open: {' > '.join(self.stack)})"
            )
            if tag in self.stack:
                while self.stack and self.stack.pop() != tag:
                    pass
            return
        self.stack.pop()
        if tag == "title":
            self.in_title = False

    def handle_data(self, data: str) -> None:
        if data.strip():
            self.seen_anything = True
        if self.in_title:
            self.title_text.append(data)

    def _check_parent(self, tag: str) -> None:
        parent = self.stack[-1] if self.stack else None
        allowed = PARENTS.get(tag)
        if allowed is not None and parent not in allowed:
            self._problem(
                f"<{tag}> inside <{parent}>; expected inside one of"
                f" {', '.join(sorted(allowed))}"
            )
        if tag in BLOCK and "p" in self.stack:
            self._problem(f"block element <{tag}> inside <p>")

    # --------------------------------------------------------------------- finish
    def finish(self) -> HTMLCheck:
        self.close()
        if self.stack:
            self._problem(f"unclosed element(s) at the end: {' > '.join(self.stack)}")
        if not self.seen_doctype:
            self._problem("no <!DOCTYPE html>")
        if not self.lang:
            self._problem("<html> without lang")
        if not self.charset:
            self._problem('no <meta charset="utf-8">')
        if not "".join(self.title_text).strip():
            self._problem("empty or missing <title>")
        for frag, line in self.fragments:
            if frag not in self.ids:
                self.result.problems.append(
                    f"line {line}: link to #{frag}, but no element has that id"
                )
        return self.result


def check_html(text: str) -> HTMLCheck:
    """Check a whole page; :attr:`HTMLCheck.problems` lists each violation with its
    line and column."""
    checker = StrictChecker()
    checker.feed(text)
    return checker.finish()
