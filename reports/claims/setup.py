"""What the claims are measured on, by name (``ClaimSetup``), and the
polygonal shadow map's default setting (``PSM_DEFAULTS``): the report's own
method, which decides the claims about it."""

from __future__ import annotations

from dataclasses import dataclass

PSM = "polygonal_shadow_map"
LIGHT_BUFFER = "light_buffer"
VIEW_INTERPOLATION = "view_interpolation"
TANAKA_TAKAHASHI = "tanaka_takahashi_buffer"
# The polygonal shadow map's default setting: the report's method (element-count critical points
# paired by 3-D points within the default tolerance, sampled maps of records, nearest row, random-ray
# fallback), with continuous point columns (the report's integer columns are `columns=snapped`, measured
# beside), and the map methods' shared depth bias at its defaults (methods.shadow_maps). PSM parameters
# that older records lack ran with these defaults, but for the bias: records without `bias_rule` ran the
# slope rule (bias 1.5, no constant) and carry an older code hash.
PSM_DEFAULTS = {"pairing": "report", "critical_points": "sampled", "storage": "records", "rows": "nearest",
                "columns": "continuous", "fallback": "rays", "self_test": "bias", "tolerance": 2.0,
                "bias_rule": "per_direction", "bias": 3.0, "bias_world": 1e-3, "max_layers": 256, "fallback_rays": 16}
# claim 4's scene families: one surface cut ever finer (more triangles, the same silhouettes) and the same
# surface cut into separate tiles (more triangles and more silhouettes)
COMPLEXITY_FAMILIES = ("complexity", "clutter")

# how claims about the report's own method are decided (rules 1-4, 6, 8, 12)
REPORT_WAY_RULE = ("Decided on the cells run with the method's default setting, the report's method ("
                   + ", ".join(f"{k}={v}" for k, v in PSM_DEFAULTS.items())
                   + "); other settings are measured beside it, each with its own verdict, and do not decide.")


@dataclass(frozen=True)
class ClaimSetup:
    """What the claims are measured on, by name: the methods, scenes and the
    one setting of the report's tables that a claim compares with. The
    defaults are this project's (``scenes/`` and ``bench/matrices/paper.toml``);
    a store with other names passes its own to ``evaluate``."""

    psm: str = PSM
    light_buffer: str = LIGHT_BUFFER
    light_buffer_sectors: int = 36  # claims 5 and 13: Table 2's light buffer has 36 sections
    table2_scene: str = "fig18b"  # claim 5: Table 2's scene, "the second image" (Fig. 18(b))
    view_interpolation: str = VIEW_INTERPOLATION
    tanaka_takahashi: str = TANAKA_TAKAHASHI
    complexity_families: tuple[str, ...] = COMPLEXITY_FAMILIES  # claim 4: scenes named <family>_<n>
    alias_image_size: tuple[int, int] = (256, 256)  # claim 6: "for a 256*256 (pixels) image"
    curved_scene: str = "fig20"  # claim 8: a curved blocker ...
    flat_scene: str = "fig20_flat"  # ... a flat one of the same cross-section ...
    box_scene: str = "fig20_box"  # ... and a box of the same extent
    long_light_prefix: str = "light_length_"  # claim 9: scenes whose info records light_length
    crossed_scene: str = "fig19c"  # claim 10: Figure 19(c)
    crossed_control: str = "fig19c_control"  # claim 10: the same blockers, no crossed critical lines
    holes_scene: str = "fig21"  # claim 11: Figure 21
    point_shadow_maps: str = "point_shadow_maps"  # claim 11: computed maps at view interpolation's positions
    polygon_reference: str = "polygon_exact"  # claims 15-16: the polygon light's analytic reference (Arvo)
    polygon_method: str = "tanaka_takahashi"  # claims 14-16: the seed's own polygon-light shading (§2.2)
    shape_scenes: tuple[str, ...] = ("fig03", "fig04")  # claim 15: pentagonal and star lights over rising exponents
    motion_scenes: tuple[str, str] = ("fig02a", "fig02b")  # claim 16: one office from two viewpoints


SETUP = ClaimSetup()
