"""The polygonal shadow map and its own modules: the method
(``method``, registered as ``polygonal_shadow_map``), its critical points
and lines (``critical_points``) and its multi-level shadow maps
(``multilevel_map``)."""

from .method import PSM_BYTES_PER_CELL, PolygonalShadowMap  # noqa: F401 (registers the method)
