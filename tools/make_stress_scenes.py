"""Writes scenes/stress/*.toml, the stability suite's scene files (run once;
the files are committed). Each scene's correct result is stated in
bench/stability.py beside its case."""

from infra.paths import REPO_ROOT
from scene_toml import table_lines  # tools/

OUT = REPO_ROOT / "scenes" / "stress"
FLOOR = [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]]


def vec(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def scene(name, description, objects, light=((-1, 0, 2), (1, 0, 2)), camera=((0, -4, 3), (0, 0, 0)),
          materials=None, fov=40.0, size=48, intensity=(1, 1, 1)):
    materials = materials or {"floor": {"kd": (0.6, 0.6, 0.6)}, "blocker": {"kd": (0.5, 0.4, 0.3)}}
    lines = [f'name = "{name}"', f'description = "{description}"', "", "[camera]",
             f"eye = {vec(camera[0])}", f"target = {vec(camera[1])}", "up = [0.0, 0.0, 1.0]", f"fov = {fov}",
             f"resolution = [{size}, {size}]", "", "[light]", f"end0 = {vec(light[0])}", f"end1 = {vec(light[1])}",
             f"intensity = {vec(intensity)}", ""]
    lines += table_lines(materials, objects, vec)
    (OUT / f"{name}.toml").write_text("\n".join(lines))


def quad(points, material="blocker", name=None):
    d = {"type": "quad", "points": points, "material": material}
    if name:
        d["name"] = name
    return d


def floor(material="floor"):
    return quad(FLOOR, material, "floor")


OUT.mkdir(parents=True, exist_ok=True)
scene("knife_perpendicular", "1: a half-plane blocker whose edge is perpendicular to the light: the penumbra is "
      "linear along the light.", [floor(), quad([[-3, -3, 1], [0, -3, 1], [0, 3, 1], [-3, 3, 1]])])
scene("knife_parallel", "2: a half-plane blocker whose edge is parallel to the light: a hard step, no penumbra "
      "across it.", [floor(), quad([[-3, 0.2, 1], [3, 0.2, 1], [3, 3, 1], [-3, 3, 1]])])
scene("small_blocker_centre", "3: a small blocker under the light's centre, hidden from both ends by plates.",
      [floor(), quad([[-0.15, -0.15, 1], [0.15, -0.15, 1], [0.15, 0.15, 1], [-0.15, 0.15, 1]]),
       quad([[-0.75, -0.3, 1.5], [-0.3, -0.3, 1.5], [-0.3, 0.3, 1.5], [-0.75, 0.3, 1.5]]),
       quad([[0.3, -0.3, 1.5], [0.75, -0.3, 1.5], [0.75, 0.3, 1.5], [0.3, 0.3, 1.5]])])
scene("grazing_open_plane", "4: an open plane lit at 85 to 89.9 degrees incidence: visibility equals the "
      "above-horizon fraction exactly (no acne). The triangle above the light shades nothing but makes the "
      "methods do their shadow work.", [quad([[-3, -1, 0], [3, -1, 0], [3, 3, 0], [-3, 3, 0]], "floor", "plane"),
                                        {"type": "triangle", "points": [[-1, -31, 1], [1, -31, 1], [0, -30, 1.2]],
                                         "material": "blocker", "name": "decoy above the light"}],
      light=((-1, -30, 0.05), (1, -30, 0.05)), camera=((0, -4, 3), (0, 1, 0)))
scene("box_on_plane", "5: a box resting on the plane: the contact shadow reaches the contact line.",
      [floor(), {"type": "box", "center": (0, 0, 0.3), "size": (0.6, 0.6, 0.6), "material": "blocker"}],
      light=((-1, 0.8, 1.5), (1, 0.8, 1.5)))
scene("near_receiver", "7: a blocker 1e-3 above the receiver, within one depth step of it.",
      [floor(), quad([[-0.5, -0.5, 1e-3], [0.5, -0.5, 1e-3], [0.5, 0.5, 1e-3], [-0.5, 0.5, 1e-3]])])
scene("long_light", "8: an unoccluded plane under a light of half-length 1000 x its height: irradiance tends to "
      "pi I H / (2 h^2).", [floor()], light=((-1000, 0, 1), (1000, 0, 1)), camera=((0, -2.5, 2), (0, 0, 0)))
scene("short_light", "9: a light of length 1e-6 at fixed power (I = 1e6): the point-light limit.", [floor()],
      light=((-5e-7, 0, 2), (5e-7, 0, 2)), intensity=(1e6, 1e6, 1e6))
scene("near_line", "10: a plane 1e-3 below the light's line and its extension.", [floor()],
      light=((-1, 0, 1e-3), (1, 0, 1e-3)), camera=((0, -3, 2), (0, 0, 0)))
scene("light_in_plane", "11: the light lies in the receiver's plane: zero irradiance, no NaN.", [floor()],
      light=((-1, 0, 0), (1, 0.5, 0)))
scene("light_through_horizon", "11: the light crosses the receiver's plane: partly below, continuous.", [floor()],
      light=((-1, 0, 0.8), (1, 0.2, -0.8)))
scene("stiff_highlight", "12: Phong exponent 1e6 on the floor, a blocker edge across the highlight, grazing view.",
      [floor("mirror"), quad([[-3, -1.35, 0.5], [3, -1.35, 0.5], [3, -3, 0.5], [-3, -3, 0.5]], "floor")],
      light=((-1, 0, 1), (1, 0, 1)), camera=((0, -3, 0.6), (0, 0, 0)),
      materials={"floor": {"kd": (0.6, 0.6, 0.6)}, "mirror": {"kd": (0.2, 0.2, 0.2), "ks": (0.8, 0.8, 0.8),
                                                               "n": 1e6}})
scene("crossed_nested", "13: crossed critical points (a high and a low blocker) and nested blockers at three depths.",
      [floor(), quad([[-0.45, -0.5, 1.5], [-0.05, -0.5, 1.5], [-0.05, 0.5, 1.5], [-0.45, 0.5, 1.5]]),
       quad([[0.05, -0.5, 0.4], [0.45, -0.5, 0.4], [0.45, 0.5, 0.4], [0.05, 0.5, 0.4]]),
       quad([[-0.6, -1.2, 1.2], [0.6, -1.2, 1.2], [0.6, -0.7, 1.2], [-0.6, -0.7, 1.2]]),
       quad([[-0.4, -1.1, 0.8], [0.4, -1.1, 0.8], [0.4, -0.8, 0.8], [-0.4, -0.8, 0.8]]),
       quad([[-0.2, -1.0, 0.4], [0.2, -1.0, 0.4], [0.2, -0.9, 0.4], [-0.2, -0.9, 0.4]])],
      light=((-1.2, 0, 2), (1.2, 0, 2)))
scene("parallel_critical_line", "14: blockers lying on the receiver (depth equal to the points'): the "
      "report's denominator (s0 - j0) + (j1 - s1) goes to 0.",
      [floor(), quad([[-0.5, -0.5, 1e-9], [0.5, -0.5, 1e-9], [0.5, 0.5, 1e-9], [-0.5, 0.5, 1e-9]]),
       {"type": "box", "center": (1.0, 0.5, 0.25), "size": (0.5, 0.5, 0.5), "material": "blocker"}])
slivers = [{"type": "triangle", "points": [[-0.6 + 0.06 * i, -0.5, 1], [-0.6 + 0.06 * (i + 1), -0.5, 1],
                                           [-0.6 + 0.06 * i + 0.03, 0.5, 1 + 1e-7 * i]], "material": "blocker"}
           for i in range(20)]
slivers += [{"type": "triangle", "points": [[-0.6 + 0.06 * (i + 1), -0.5, 1], [-0.6 + 0.06 * i + 0.03, 0.5, 1 + 1e-7 * i],
                                            [-0.6 + 0.06 * (i + 1) + 0.03, 0.5, 1 + 1e-7 * (i + 1)]],
             "material": "blocker"} for i in range(19)]
scene("slivers_and_cracks", "15: a blocker of sliver triangles sharing edges (no light through the cracks), two "
      "coplanar overlapping blockers, and a blocker split along a diagonal.",
      [floor(), *slivers,
       quad([[0.7, -0.4, 1.2], [1.3, -0.4, 1.2], [1.3, 0.2, 1.2], [0.7, 0.2, 1.2]]),
       quad([[0.9, -0.2, 1.2], [1.5, -0.2, 1.2], [1.5, 0.4, 1.2], [0.9, 0.4, 1.2]]),
       quad([[-1.5, 0.6, 0.9], [-0.9, 0.6, 0.9], [-0.9, 1.2, 0.9], [-1.5, 1.2, 0.9]])])
scene("curved_long_light", "16: a sphere under a light long enough that its end maps see different objects.",
      [floor(), {"type": "sphere", "center": (0, 0, 0.6), "radius": 0.4, "subdivisions": 3, "material": "blocker"},
       {"type": "box", "center": (-2.2, 0, 0.9), "size": (0.3, 0.3, 1.8), "material": "blocker"},
       {"type": "box", "center": (2.2, 0, 0.9), "size": (0.3, 0.3, 1.8), "material": "blocker"}],
      light=((-4, 0, 1.6), (4, 0, 1.6)))
scene("long_light_posts", "16: a light long enough that its end maps see different objects (posts beside the "
      "ends, seen by one end's map only).",
      [floor(), {"type": "box", "center": (-2.2, 0, 0.9), "size": (0.3, 0.3, 1.8), "material": "blocker"},
       {"type": "box", "center": (2.2, 0, 0.9), "size": (0.3, 0.3, 1.8), "material": "blocker"},
       quad([[-0.3, -0.3, 0.8], [0.3, -0.3, 0.8], [0.3, 0.3, 0.8], [-0.3, 0.3, 0.8]])],
      light=((-4, 0, 1.6), (4, 0, 1.6)))
scene("crossed_depths", "17: overlapping blockers at different depths: a narrow high bar across the light (0.4 "
      "below it) crossing over a wide low plate along it (0.4 above the floor), a plus sign in plan; where a "
      "point's row holds both, one average blocker depth (PCSS) is wrong for both (each alone: PCSS visibility "
      "error 0.002 and 0.012 at 48x48, both: 0.136).",
      [floor(), quad([[-0.15, -0.8, 1.6], [0.15, -0.8, 1.6], [0.15, 0.8, 1.6], [-0.15, 0.8, 1.6]],
                     name="high bar across the light"),
       quad([[-0.7, -0.5, 0.4], [0.7, -0.5, 0.4], [0.7, 0.5, 0.4], [-0.7, 0.5, 0.4]],
            name="low plate along the light")], fov=25.0)
fixtures = [quad([[-3, -3, 2], [3, -3, 2], [3, 3, 2], [-3, 3, 2]], "fixture", "ceiling"),
            quad([[-1.5, 0, 1.7], [1.5, 0, 1.7], [1.5, 0, 2.3], [-1.5, 0, 2.3]], "fixture", "baffle"),
            {"type": "triangle", "points": [[-1, 0, 2], [1, 0, 2], [0, 0.5, 1.6]], "material": "fixture",
             "name": "fin"}]
flush = dict(camera=((0, -2.9, 1.5), (0, 0, 0)), fov=60.0,
             materials={"floor": {"kd": (0.6, 0.6, 0.6)}, "blocker": {"kd": (0.5, 0.4, 0.3)},
                        "fixture": {"kd": (0.5, 0.5, 0.5)}})
scene("flush_tube", "18: a tube flush in the ceiling, inside a baffle hanging across it and along a slanted fin's "
      "edge: the light lies in three surfaces' planes, which hide nothing; the floor is unshadowed.", [floor(), *fixtures], **flush)
scene("flush_tube_blocker", "18: the flush tube over Fig. 15's blocker: the fixtures hide nothing, the blocker "
      "casts its penumbra.",
      [floor(), *fixtures, {"type": "triangle", "points": [[-0.6, -0.5, 1], [0.6, -0.4, 1], [0.1, 0.6, 1]],
                            "material": "blocker", "name": "blocker"}], **flush)
print("wrote", len(list(OUT.glob("*.toml"))), "scenes to", OUT)
