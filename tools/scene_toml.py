"""What the scene-writing tools (make_stress_scenes.py, make_polygon_scenes.py) write alike."""


def table_lines(materials: dict, objects: list, vec) -> list[str]:
    """The ``[materials.NAME]`` tables and ``[[objects]]`` of a scene file, vectors written by ``vec``."""
    lines = []
    for m, p in materials.items():
        lines.append(f"[materials.{m}]")
        for k, v in p.items():
            lines.append(f"{k} = {vec(v) if isinstance(v, tuple) else repr(float(v))}")
        lines.append("")
    for o in objects:
        lines.append("[[objects]]")
        for k, v in o.items():
            if k == "points":
                lines.append("points = [" + ", ".join(vec(p) for p in v) + "]")
            elif isinstance(v, str):
                lines.append(f'{k} = "{v}"')
            elif isinstance(v, (list, tuple)):
                lines.append(f"{k} = {vec(v)}")
            else:
                lines.append(f"{k} = {v!r}")
        lines.append("")
    return lines
