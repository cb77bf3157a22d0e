"""Multi-layer view interpolation (after Max & Ohsaki 1995, the multi-layer
Z-buffers the report sets its multi-level maps against): view interpolation
(``methods.algorithms.view_interpolation``) whose end maps keep every hit
of each cell's ray, not only the first, and whose in-between maps warp
every layer. A surface that neither end sees first (behind a blocker from
both ends: the report's "hole problem", Fig. 21) is in a deeper layer of
an end map, and its warp fills the cells that single-layer view
interpolation leaves as holes.

The end maps are the polygonal shadow map's multi-level maps
(``polygonal_shadow_map.multilevel_map.render_multilevel_map``: one Dr.Jit
kernel a layer of hits, at most ``max_layers`` per cell), cast in view
interpolation's frame (fitted to the shaded points from both ends). Their
records become dense layer maps, all layers of both ends are warped to
every in-between position by view interpolation's warp kernel, and the
nearest warp per cell wins (the kernel
``methods.kernels.multilayer_view_interpolation``). Positions, weights,
hole filling, the combine and the render's depth tests are view
interpolation's. With ``max_layers = 1`` the maps are view
interpolation's, bit for bit (tests/test_multilayer_vi.py).

Spans join neighbouring texels of the same layer: a surface that passes
from layer 1 to layer 0 between two cells is joined there by the two
texels' own cells only (see the kernel's module)."""

from __future__ import annotations

from ..interface import Context, Param
from ..kernels import multilayer_view_interpolation as ml_kernels
from ..registry import register
from ..shadow_maps import fit_frame, map_cell_bytes, receiver_texel
from .polygonal_shadow_map.multilevel_map import render_multilevel_map
from .view_interpolation import WARP_BYTES_PER_CELL, ViewInterpolation, light_positions


@register
class MultilayerViewInterpolation(ViewInterpolation):
    name = "multilayer_view_interpolation"
    quality_param = "views"
    title = "multi-layer view interpolation"
    citation = "Max & Ohsaki 1995 (multi-layer Z-buffers); report §4.1-4.2 (the hole problem), Fig. 21"
    params = ViewInterpolation.params[:1] + (
        Param("max_layers", 8, "build", "most hits kept per end-map cell (every layer is warped; 1: view "
              "interpolation's maps)", int, minimum=1, maximum=256),
    ) + ViewInterpolation.params[1:]
    build_stages = ("multi-level map 0", "multi-level map 1", "interpolated maps")
    render_stages = ("rendering", "shading")

    @classmethod
    def estimated_bytes(cls, scene, params: dict) -> int:
        """K + 2 maps kept and the warps of one position, with every one of
        ``max_layers`` layers of both ends warped: view interpolation's
        measured warp bytes per cell times the layers (not measured for
        this method; an upper bound where the scene has fewer layers)."""
        maps = params["views"] + 2
        return params["resolution"] ** 2 * (params["max_layers"] * WARP_BYTES_PER_CELL
                                            + maps * map_cell_bytes(params["self_test"]))

    def build(self, ctx: Context) -> None:
        p = self.build_params
        with_ids = p["self_test"] == "id"
        bytes_per_cell = 8 if with_ids else 4
        r = p["resolution"]
        ends = []
        for name, s in (("multi-level map 0", 0.0), ("multi-level map 1", 1.0)):
            with ctx.stage(name) as st:
                if s == 0.0:  # the frame fitted to the points is part of the first map's work (timed)
                    self.frame = fit_frame(ctx.scene.light, ctx.gbuffer.position, r)
                mlm = render_multilevel_map(ctx.caster, self.frame, s, p["max_layers"], "records", with_ids)
                layers, ids = ml_kernels.dense_layers(mlm.offsets, mlm.depth_stored, mlm.triangle, r,
                                                      max(mlm.layers, 1))
                st.bytes = mlm.nbytes
                st.detail = mlm.report_model_bytes() | {"layers": mlm.layers}
                ends.append((layers, ids))
        (layers0, ids0), (layers1, ids1) = ends
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)  # a diagnostic: not timed
        self.map0, self.map1 = layers0[0], layers1[0]
        self.positions, self.weights = light_positions(p["views"] + 2, p["quadrature"])
        morphed = self.positions if p["quadrature"] == "midpoint" else self.positions[1:-1]
        with ctx.stage("interpolated maps") as st:
            dx = (self.frame.x_range[1] - self.frame.x_range[0]) / r
            maps, map_ids, holes = ml_kernels.morph(layers0, layers1, ids0, ids1, morphed, self.frame.length, dx,
                                                    p["connect"], p["holes"])
            ctx.count(texels=len(maps) * r ** 2)  # the morphed maps written (methods.work)
            if p["quadrature"] == "midpoint":
                self.maps, self.ids = maps, (map_ids if with_ids else None)
            else:
                self.maps = [layers0[0], *maps, layers1[0]]
                self.ids = [ids0[0], *map_ids, ids1[0]] if with_ids else None
            st.bytes = sum(m.nbytes for m in maps) + (sum(i.nbytes for i in map_ids) if with_ids else 0)
            st.detail = {"hole_texels": holes, "bytes_per_cell": bytes_per_cell,
                         "layers": [len(layers0), len(layers1)]}
        self.info["hole_texels"] = holes
        self.info["hole_filling"] = p["holes"]
        self.info["layers"] = [len(layers0), len(layers1)]
