"""One module per ``sulcus-lab`` subcommand.

Each module defines ``NAME`` (the subcommand), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. :mod:`sulcus_lab.cli` imports them
lazily, so a heavy dependency of one command does not slow the others' ``--help``.
"""
