"""Process exit statuses of every bslip_ros executable (documented in docs/nodes.md)."""

EXIT_OK = 0
#: bad command line, parameter file or parameter value
EXIT_USAGE = 2
#: the walk ended by a failure (fall, flight, ...) under shutdown_on_done / --strides
EXIT_WALK_FAILED = 3
