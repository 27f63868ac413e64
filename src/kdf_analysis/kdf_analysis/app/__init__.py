"""The ``kdf`` command line: ``main`` (the entry point), one module per command, each with its
own parser, and ``common`` (what several commands share)."""
