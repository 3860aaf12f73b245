"""One module per ``sulcus-lab`` subcommand.

Each module defines ``add_arguments(parser)`` (every option with a help text) and
``run(args) -> int``; :data:`sulcus_lab.cli.COMMANDS` names it and its one-line help,
:data:`sulcus_lab.cli.EXAMPLES` its example command lines. :mod:`sulcus_lab.cli`
imports them lazily, so a heavy dependency of one command does not slow the others'
``--help``. ``_options`` holds the options several commands share (``--out`` with
its deprecated ``--out-dir`` spelling).
"""
