"""The ``scpm`` subcommands, one module each.

Every module here defines ``add_parser(commands)``, which adds its subparser to the
``argparse`` sub-parsers object ``commands`` and sets ``run`` as its handler, and
``run(args) -> int``, which returns the exit code. Modules parse and call the library;
the science lives in the library.
"""
