"""The common scene interface, the shared shading over light segments, the
method interface, and one module per shadow method (``methods.algorithms``)."""
