"""The ``npst-robot`` command line: one thin module per command (see :mod:`.main`)."""
