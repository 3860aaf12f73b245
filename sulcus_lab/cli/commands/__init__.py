"""One module per ``sulcus-lab`` subcommand.

Each module defines ``add_arguments(parser)`` (every option with a help text) and
``run(args) -> int``: it parses, calls the library and prints, nothing else (no other
module imports a command). :data:`sulcus_lab.cli.app.COMMANDS` names it and its
one-line help, :data:`sulcus_lab.cli.app.EXAMPLES` its example command lines.
:func:`sulcus_lab.cli.app.build_parser` imports every command module to build the
parser, so a command imports the library inside ``run`` (the lazy imports of this
package): ``sulcus-lab --help`` then loads none of pandas, scipy, h5py or matplotlib.
:mod:`sulcus_lab.cli.options` holds the options several commands share (``--out``
with its deprecated ``--out-dir`` spelling).
"""
