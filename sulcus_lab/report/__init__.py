"""The static HTML report of processed folders: :mod:`.collect` gathers what a page
shows from a processed folder's files, :mod:`.html` renders and writes ``report.html``
and a batch ``index.html`` (Jinja2 templates in ``templates/``), :mod:`.check` is the
strict HTML check the tests apply to them."""
