"""The ``bslip`` command line: one sub-command module per topic (see :mod:`.main`)."""
