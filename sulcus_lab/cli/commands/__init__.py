"""One module per ``sulcus-lab`` subcommand.

Each module defines ``add_arguments(parser)`` (every option with a help text) and
``run(args) -> int``: it parses, calls the library and prints, nothing else (no other
module imports a command). :data:`sulcus_lab.cli.app.COMMANDS` names it and its
one-line help, :data:`sulcus_lab.cli.app.EXAMPLES` its example command lines.
:mod:`sulcus_lab.cli.app` imports them lazily, so a heavy dependency of one command
does not slow the others' ``--help``. :mod:`sulcus_lab.cli.options` holds the
options several commands share (``--out`` with its deprecated ``--out-dir`` spelling).
"""
