"""The ``penumbra`` command line, on top of every other package: the
parser and the error handling (``cli.main``)."""
