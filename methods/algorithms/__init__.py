"""One module per shadow method; each registers itself (``methods.registry``)."""
