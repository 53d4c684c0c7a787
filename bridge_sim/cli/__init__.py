"""The ``bridge-sim`` command line: ``main`` holds a lazy command table (one module per
command, imported only when that command runs) and ``common`` the shared argument types
and progress display."""
