"""The ``sulcus-lab`` command line: :mod:`.app` (the parser, conventions and
``main``), :mod:`.options` (options several commands share) and :mod:`.commands`
(one thin module per subcommand)."""

from sulcus_lab.cli.app import main

__all__ = ["main"]
