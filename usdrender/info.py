"""`usdrender info STAGE`: what a render of the stage would contain and what it would skip."""

from __future__ import annotations

import json
import math

import numpy as np
from pxr import Usd, UsdGeom
from rich.table import Table

from usdrender import log
from usdrender.scene import extract_scene, open_stage, resolve_time
from usdrender.scene.render_settings import read_render_settings
from usdrender.scene.types import CYLINDER, DISK, DISTANT, KIND_NAMES, NO_CONE, RECT, SPHERE, Dome


def dome_info(dome: Dome) -> dict:
    """A DomeLight as `info` shows it: its texture (None: a uniform sky), layout and size."""
    return {"path": dome.path, "texture": dome.texture,
            "format": dome.format if dome.texture else None,
            "resolution": list(dome.resolution) if dome.resolution else None,
            "radiance": list(dome.radiance)}


def stage_info(path: str, load_payloads: bool = True, material_purpose: str = "preview",
               complexity: str = "low") -> dict:
    from usdrender.scene.subdivision import check_complexity
    from usdrender.usd_diagnostics import captured

    check_complexity(complexity)
    log.take_warnings()
    with captured():  # USD's own diagnostics become warnings, as in render
        stage = open_stage(path, load_payloads)
        time = resolve_time(stage, None)
        scene = extract_scene(stage, time, stage_path=path, material_purpose=material_purpose,
                              complexity=complexity)
    prims = list(Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies()))
    instancers = [p for p in prims if p.IsA(UsdGeom.PointInstancer)]
    settings = read_render_settings(stage, None, time)
    return {
        "stage": path,
        "up_axis": scene.metadata["up_axis"],
        "meters_per_unit": scene.metadata["meters_per_unit"],
        "time_codes": [stage.GetStartTimeCode(), stage.GetEndTimeCode()]
        if stage.HasAuthoredTimeCodeRange() else None,
        "cameras": [str(p.GetPath()) for p in prims if p.IsA(UsdGeom.Camera)],
        "lights": [light_info(light, scene) for light in scene.lights],
        "domes": [dome_info(d) for d in scene.domes],
        "material_purpose": material_purpose,
        "complexity": complexity,
        "materials": [m.path for m in scene.materials if not m.is_fallback],
        # material -> the binding rules (direct or collection, purpose, strength) that bound it,
        # with how many prims each bound
        "bindings": {m.path: m.bindings for m in scene.materials if not m.is_fallback},
        # UsdPreviewSurface input -> the primvar it reads, for the readers that reach the
        # vertex data (the others are in "skipped")
        "primvar_readers": {m.path: {**{name: m.primvars.rgb for name in m.rgb_inputs},
                                     **{name: m.primvars.a for name in m.a_inputs}}
                            for m in scene.materials
                            if not m.is_fallback and (m.rgb_inputs or m.a_inputs)},
        "skeletons": skeleton_info(scene.skeletons),
        "meshes": len(scene.meshes),
        "instances": int(sum(m.instances.shape[0] for m in scene.meshes)),
        "triangles": scene.triangle_count,
        "instancers": [{"path": str(p.GetPath()),
                        "instances": len(UsdGeom.PointInstancer(p).GetProtoIndicesAttr().Get(time)
                                         or [])} for p in instancers],
        "render_settings": None if settings is None else {
            "path": settings.path, "resolution": settings.resolution, "camera": settings.camera,
            "products": [{"name": pr.name, "vars": [v.source for v in pr.vars]}
                         for pr in settings.products]},
        "skipped": log.take_warnings(),
    }


def skeleton_info(summary) -> dict:
    """The UsdSkel skeletons, animations and skinned meshes that the render poses."""
    if summary is None:
        return {"skeletons": [], "animations": [], "skinned_meshes": [], "methods": {},
                "blend_shapes": 0}
    return {"skeletons": summary.skeletons, "animations": summary.animations,
            "skinned_meshes": summary.skinned_meshes, "methods": summary.methods,
            "blend_shapes": summary.blend_shapes}


def _skeleton_line(skel: dict) -> str:
    if not skel["skeletons"]:
        return "none"
    methods = ", ".join(f"{name} x{count}" for name, count in sorted(skel["methods"].items()))
    return (f"{len(skel['skeletons'])} skeleton(s), {len(skel['animations'])} animation(s), "
            f"{len(skel['skinned_meshes'])} skinned mesh(es)" + (f" ({methods})" if methods else "")
            + (f", {skel['blend_shapes']} blend shape(s)" if skel["blend_shapes"] else ""))


def light_info(light, scene) -> dict:
    """Type, world size, shaping and texture of one light, for `usdrender info`."""
    def length(v) -> float:
        return round(float(np.linalg.norm(v)), 6)

    size: dict = {}
    if light.kind == SPHERE:
        size = {"radius": round(light.radius, 6)}
    elif light.kind == RECT:
        size = {"width": 2 * length(light.axis_u), "height": 2 * length(light.axis_v)}
    elif light.kind == DISK:
        size = {"radius": length(light.axis_u)}
    elif light.kind == CYLINDER:
        size = {"length": 2 * length(light.axis_u), "radius": round(light.radius, 6)}
    shaping: dict = {}
    if light.cone[0] < NO_CONE:
        shaping["cone_angle"] = round(math.degrees(light.cone[0]), 4)
        if light.cone[1] < light.cone[0]:
            shaping["cone_softness"] = round(1.0 - light.cone[1] / light.cone[0], 4)
    if light.focus > 0.0:
        shaping["focus"] = light.focus
        shaping["focus_tint"] = list(light.focus_tint)
    if light.ies >= 0:
        shaping["ies"] = scene.ies_profiles[light.ies].path
        shaping["ies_angle_scale"] = light.ies_angle_scale
        shaping["ies_normalize"] = light.ies_scale != 1.0
    out = {"path": light.path, "kind": KIND_NAMES[light.kind], "radiant": light.radiant, **size,
           "shaping": shaping or None, "shadow": shadow_info(light),
           "texture": scene.light_textures[light.texture].path if light.texture >= 0 else None}
    if light.kind != DISTANT and (light.diffuse != 1.0 or light.specular != 1.0):
        out.update(diffuse=light.diffuse, specular=light.specular)
    return out


def shadow_info(light) -> dict:
    """A light's ShadowAPI settings as `info` shows them: whether it casts shadows and, when it
    does, its shadow colour and the distance limit and falloff where authored (None: no limit)."""
    if not light.shadow_enable:
        return {"enable": False}
    return {"enable": True, "color": list(light.shadow_color),
            "distance": light.shadow_distance if light.shadow_distance > 0.0 else None,
            "falloff": light.shadow_falloff if light.shadow_falloff > 0.0 else None,
            "falloff_gamma": light.shadow_falloff_gamma}


def _shadow_text(shadow: dict) -> str:
    if not shadow["enable"]:
        return "no shadows"
    parts = ["shadows"]
    if any(shadow["color"]):
        parts.append("colour " + " ".join(f"{c:g}" for c in shadow["color"]))
    if shadow["distance"] is not None:
        parts.append(f"distance {shadow['distance']:g}")
    if shadow["falloff"] is not None:
        parts.append(f"falloff {shadow['falloff']:g} (gamma {shadow['falloff_gamma']:g})")
    return parts[0] + (" " + ", ".join(parts[1:]) if len(parts) > 1 else "")


def _light_line(x: dict) -> str:
    size = ", ".join(f"{k} {x[k]:g}" for k in ("width", "height", "length", "radius") if k in x)
    parts = [f"{x['path']} ({x['kind']}{': ' + size if size else ''})"]
    if x["shaping"]:
        parts.append("shaping " + ", ".join(f"{k} {v}" for k, v in x["shaping"].items()))
    parts.append(_shadow_text(x["shadow"]))
    if x["texture"]:
        parts.append(f"texture {x['texture']}")
    return "; ".join(parts)


def print_info(path: str, as_json: bool, load_payloads: bool = True,
               material_purpose: str = "preview", complexity: str = "low") -> dict:
    info = stage_info(path, load_payloads, material_purpose, complexity)
    if as_json:
        print(json.dumps(info, indent=2))
        return info
    table = Table(title=path, show_header=False, title_justify="left")
    table.add_row("up axis / metersPerUnit", f"{info['up_axis']} / {info['meters_per_unit']}")
    table.add_row("cameras", ", ".join(info["cameras"]) or "none (the stage is framed)")
    table.add_row("lights", "\n".join(_light_line(x) for x in info["lights"]))
    if info["domes"]:
        table.add_row("domes", "\n".join(
            f"{d['path']}: {d['texture']} ({d['format']}, {d['resolution'][0]}x{d['resolution'][1]})"
            if d["texture"] else f"{d['path']}: uniform sky" for d in info["domes"]))
    table.add_row(f"materials ({info['material_purpose']} purpose)", "\n".join(
        f"{path}: " + "; ".join(f"{rule} x{count}" for rule, count in info["bindings"][path].items())
        for path in info["materials"]) or "none")
    if info["primvar_readers"]:
        table.add_row("primvar readers", "\n".join(
            f"{path}: " + ", ".join(f"{name} <- {pv}" for name, pv in inputs.items())
            for path, inputs in info["primvar_readers"].items()))
    table.add_row("meshes / instances", f"{info['meshes']} / {info['instances']}")
    table.add_row("skeletons (UsdSkel)", _skeleton_line(info["skeletons"]))
    table.add_row("triangles drawn", f"{info['triangles']:,}")
    table.add_row("point instancers", ", ".join(f"{x['path']} ({x['instances']})"
                                                for x in info["instancers"]) or "none")
    rs = info["render_settings"]
    table.add_row("render settings", "none" if rs is None else
                  f"{rs['path']}: {', '.join(p['name'] for p in rs['products']) or 'no products'}")
    table.add_row("skipped / warnings", "\n".join(info["skipped"]) or "nothing")
    log.print_table(table)  # never cut short, not even in a pipe
    return info
