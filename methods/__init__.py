"""The common scene interface, the shared shading over light segments, the
method interface, and one module (the polygonal shadow map: one package) per
shadow method (``methods.algorithms``)."""
