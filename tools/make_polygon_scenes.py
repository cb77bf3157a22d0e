"""Writes scenes/polygon/*.toml, the six images of the seed's §2.2 (Figs. 2-5) as scenes lit by a
polygonal light (run once; the files are committed). No shadows are computed for polygon lights (§2.2:
"no shadows were computed"), so objects may float.

- fig02a, fig02b: an office (floor, two walls, a desk, a cabinet) under a rectangular ceiling panel, from
  two viewpoints; the glossy floor and desk top carry highlights that move with the view.
- fig03, fig04: a pentagonal and a star-shaped light over three glossy panels of Phong exponent 10, 100
  and 1000. Each panel is tilted so that the light's mirror image falls at its centre for this camera (its
  normal is the half-vector of the directions to the eye and to the light's centroid), so each exponent
  shows its highlight, and the shape of the light as the exponent rises.
- fig05a, fig05b: three objects (two spheres and a box) over a floor, with the roughness (exponent 20, then
  200) and the view angle changed.
"""

import numpy as np

from infra.paths import REPO_ROOT
from scene_toml import table_lines  # tools/

OUT = REPO_ROOT / "scenes" / "polygon"


def vec(v):
    return "[" + ", ".join(repr(round(float(x), 9)) for x in v) + "]"


def regular(k, radius, centre, phase=np.pi / 2, inner=None):
    """A regular k-gon (or a k-pointed star with ``inner`` radius) in the plane z = centre[2], its vertices
    clockwise seen from above, so that its front side (the right-hand normal) faces down."""
    n = 2 * k if inner else k
    a = phase - np.arange(n) * 2 * np.pi / n
    r = np.where(np.arange(n) % 2 == 0, radius, inner) if inner else np.full(n, radius)
    return np.stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a), np.full(n, centre[2])], axis=1)


def facing_quad(centre, normal, half):
    """A square of half-side ``half`` centred at ``centre`` with the given normal."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross([0.0, 0.0, 1.0], n) if abs(n[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    c = np.asarray(centre, float)
    return [c - half * u - half * w, c + half * u - half * w, c + half * u + half * w, c - half * u + half * w]


def scene(name, description, light, materials, objects, eye, target, fov=40.0, size=256, radiance=(10, 10, 10)):
    lines = [f'name = "{name}"', f'description = "{description}"', "", "[camera]", f"eye = {vec(eye)}",
             f"target = {vec(target)}", "up = [0.0, 0.0, 1.0]", f"fov = {fov}", f"resolution = [{size}, {size}]", "",
             "[light]", 'kind = "polygon"', "vertices = [" + ", ".join(vec(p) for p in light) + "]",
             f"radiance = {vec(radiance)}", 'sides = "front"', ""]
    lines += table_lines(materials, objects, vec)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"{name}.toml").write_text("\n".join(lines))


def quad(name, points, material):
    return {"name": name, "type": "quad", "points": points, "material": material}


def office(name, eye, target, which):
    light = np.array([[-0.6, 1.1, 2.4], [0.6, 1.1, 2.4], [0.6, 0.5, 2.4], [-0.6, 0.5, 2.4]])  # faces down
    materials = {"floor": {"kd": (0.35, 0.3, 0.25), "ks": (0.4, 0.4, 0.4), "n": 60.0},
                 "wall": {"kd": (0.7, 0.7, 0.65)},
                 "desk": {"kd": (0.45, 0.25, 0.1), "ks": (0.3, 0.3, 0.3), "n": 40.0},
                 "cabinet": {"kd": (0.3, 0.35, 0.45), "ks": (0.2, 0.2, 0.2), "n": 15.0}}
    objects = [quad("floor", [[-3, -2.5, 0], [3, -2.5, 0], [3, 2.5, 0], [-3, 2.5, 0]], "floor"),
               quad("back wall", [[-3, 2.5, 0], [3, 2.5, 0], [3, 2.5, 3], [-3, 2.5, 3]], "wall"),
               quad("left wall", [[-3, -2.5, 0], [-3, 2.5, 0], [-3, 2.5, 3], [-3, -2.5, 3]], "wall"),
               {"name": "desk", "type": "box", "center": [0.9, 1.2, 0.375], "size": [1.6, 0.8, 0.75],
                "material": "desk"},
               {"name": "cabinet", "type": "box", "center": [-2.3, 1.8, 0.6], "size": [0.8, 0.6, 1.2],
                "rotation": [0.0, 0.0, 10.0], "material": "cabinet"}]
    scene(name, f"Report Fig. 2({which}): an office under a rectangular ceiling light; the glossy floor and desk "
                "carry highlights that move with the viewpoint.", light, materials, objects, eye, target, fov=60.0,
          radiance=(8, 8, 8))


def panels(name, light, figure, words):
    eye, target = np.array([0.0, -4.2, 2.0]), np.array([0.0, 0.0, 0.4])
    centroid = light.mean(axis=0)
    materials = {"floor": {"kd": (0.5, 0.5, 0.5)}}
    objects = [quad("floor", [[-3, -3, -0.6], [3, -3, -0.6], [3, 3, -0.6], [-3, 3, -0.6]], "floor")]
    for x, e in zip((-1.35, 0.0, 1.35), (10, 100, 1000)):
        c = np.array([x, 0.0, 0.0])
        h = (eye - c) / np.linalg.norm(eye - c) + (centroid - c) / np.linalg.norm(centroid - c)
        materials[f"phong_{e}"] = {"kd": (0.15, 0.15, 0.18), "ks": (0.8, 0.8, 0.8), "n": float(e)}
        objects.append(quad(f"panel n={e}", facing_quad(c, h, 0.6), f"phong_{e}"))
    scene(name, f"Report Fig. {figure}: a {words} light over three glossy panels of Phong exponent 10, 100 and "
                "1000, each tilted to show the light's mirror image at its centre.", light, materials, objects, eye,
          target, fov=45.0, radiance=(6, 6, 6))


def objects(name, exponent, eye, which):
    light = regular(4, 0.7, (0.3, -0.4, 3.0), phase=np.pi / 4)
    gloss = {"kd": (0.35, 0.2, 0.15), "ks": (0.5, 0.5, 0.5), "n": float(exponent)}
    materials = {"floor": {"kd": (0.55, 0.55, 0.5)}, "red": gloss,
                 "blue": {"kd": (0.15, 0.2, 0.4), "ks": (0.5, 0.5, 0.5), "n": float(exponent)},
                 "green": {"kd": (0.15, 0.4, 0.2), "ks": (0.5, 0.5, 0.5), "n": float(exponent)}}
    objects = [quad("floor", [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], "floor"),
               {"name": "sphere", "type": "sphere", "center": [-0.9, 0.2, 0.9], "radius": 0.55,
                "subdivisions": 4, "material": "red"},
               {"name": "box", "type": "box", "center": [0.6, 0.5, 0.8], "size": [0.8, 0.8, 0.8],
                "rotation": [0.0, 0.0, 30.0], "material": "blue"},
               {"name": "small sphere", "type": "sphere", "center": [0.2, -0.8, 0.5], "radius": 0.3,
                "subdivisions": 4, "material": "green"}]
    scene(name, f"Report Fig. 5({which}): three floating objects under a square light, Phong exponent "
                f"{exponent}; roughness and view angle changed between (a) and (b).", light, materials, objects,
          eye, (0.0, 0.0, 0.6), fov=45.0, radiance=(8, 8, 8))


if __name__ == "__main__":
    office("fig02a", (-1.5, -2.3, 2.2), (0.2, 0.6, 0.3), "a")
    office("fig02b", (2.3, -2.1, 2.0), (-0.4, 0.8, 0.3), "b")
    panels("fig03", regular(5, 0.55, (0.0, 0.6, 2.6)), "3", "pentagonal")
    panels("fig04", regular(5, 0.65, (0.0, 0.6, 2.6), inner=0.27), "4", "star-shaped")
    objects("fig05a", 20, (0.0, -4.0, 2.2), "a")
    objects("fig05b", 200, (-3.0, -2.6, 1.4), "b")
