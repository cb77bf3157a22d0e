"""Tanaka & Takahashi's shading of a Lambertian polygon light (seed §2.2,
its ref. [1]): the diffuse term by Lambert's contour formula (Nishita &
Nakamae), the Phong specular term in polar coordinates about the viewer's
mirror vector, the polygon projected onto the unit sphere and split by great
circles into pieces whose angular limits come from a rotation about the
mirror vector, the inner (polar) integral analytic and the outer (azimuth)
integrand fitted by a Chebyshev polynomial of degree ``chebyshev_degree``
that is integrated exactly. Unshadowed, as in §2.2 (README "The model").

``sample_placement`` picks where the fit samples each piece's integrand:
``regular`` (the report's regular samples: d + 1 equispaced points, ends
included) or ``chebyshev_nodes`` (the zeros of T_{d+1}). The kernels:
``methods.kernels.polygon_lambert`` (D, visibility) and
``methods.kernels.polygon_specular`` (S; its docstring has the pieces, the
clipping and the inner integral).

Work (``shading_evaluations``): one per (point, edge) term of the Lambert
sum, plus one per inner integral of the specular fit (2 K (d + 1) a point
with ks > 0: the K edge pieces and K horizon pieces at d + 1 samples)."""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method, Param
from ..kernels import polygon_lambert, polygon_specular
from ..polygon_shading import polygon_outputs, shiny_points
from ..registry import register
from ..shading import Shading, ShadingWork


def polygon_shading(scene, gb, specular) -> Shading:
    """The shared model's outputs from D and visibility (the Lambert kernel) and
    ``specular(shiny_index) -> (S [shiny], evaluations)`` for the points with ks > 0."""
    D, visibility = polygon_lambert.lambert(scene.light, gb.position, gb.normal)
    S = np.zeros(gb.count)
    shiny = shiny_points(scene, gb)
    evaluations = 0
    if shiny.size:
        S[shiny], evaluations = specular(shiny)
    work = ShadingWork(diffuse_segments=gb.count * len(scene.light.vertices), specular_segments=int(shiny.size),
                       specular_evaluations=int(evaluations))
    return polygon_outputs(scene, gb, D, S, visibility, work)


@register
class TanakaTakahashi(Method):
    name = "tanaka_takahashi"
    title = "Tanaka-Takahashi (polygon light: Lambert + Chebyshev-fitted Phong)"
    citation = "Tanaka & Takahashi 1991 (seed ref. [1]); report §2.2"
    light_kinds = ("polygon",)
    segment_shading = False  # its own Chebyshev fit, not the segment shading's rules
    quality_param = "chebyshev_degree"
    params = (
        Param("chebyshev_degree", 16, "render", "degree d of the Chebyshev fit of each piece's azimuth "
              "integrand (d + 1 samples a piece)", int, minimum=polygon_specular.DEGREES[0],
              maximum=polygon_specular.DEGREES[1]),
        Param("sample_placement", "chebyshev_nodes", "render", "where the fit samples a piece: 'regular' "
              "(the report's equispaced samples, ends included) or 'chebyshev_nodes' (zeros of T_{d+1})", str,
              choices=polygon_specular.PLACEMENTS),
    )

    def render(self, ctx: Context, chebyshev_degree: int, sample_placement: str) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        with ctx.stage(self.render_stage):
            _, _, n_all = scene.material_arrays()

            def specular(shiny):
                return polygon_specular.specular(scene.light, gb.position[shiny], gb.normal[shiny],
                                                 gb.view[shiny], n_all[gb.material[shiny]], chebyshev_degree,
                                                 sample_placement)

            return polygon_shading(scene, gb, specular)
