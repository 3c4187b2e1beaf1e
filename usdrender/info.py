"""`usdrender info STAGE`: what a render of the stage would contain and what it would skip."""

from __future__ import annotations

import json

from pxr import Usd, UsdGeom
from rich.console import Console
from rich.table import Table

from usdrender import log
from usdrender.scene import extract_scene, open_stage, resolve_time
from usdrender.scene.render_settings import read_render_settings
from usdrender.scene.types import DISTANT, Dome


def dome_info(dome: Dome) -> dict:
    """A DomeLight as `info` shows it: its texture (None: a uniform sky), layout and size."""
    return {"path": dome.path, "texture": dome.texture,
            "format": dome.format if dome.texture else None,
            "resolution": list(dome.resolution) if dome.resolution else None,
            "radiance": list(dome.radiance)}


def stage_info(path: str, load_payloads: bool = True) -> dict:
    log.take_warnings()
    stage = open_stage(path, load_payloads)
    time = resolve_time(stage, None)
    scene = extract_scene(stage, time, stage_path=path)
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
        "lights": [{"path": light.path, "kind": "distant" if light.kind == DISTANT else "sphere",
                    "radiant": light.radiant} for light in scene.lights],
        "domes": [dome_info(d) for d in scene.domes],
        "materials": [m.path for m in scene.materials if not m.is_fallback],
        # UsdPreviewSurface input -> the primvar it reads, for the readers that reach the
        # vertex data (the others are in "skipped")
        "primvar_readers": {m.path: {**{name: m.primvars.rgb for name in m.rgb_inputs},
                                     **{name: m.primvars.a for name in m.a_inputs}}
                            for m in scene.materials
                            if not m.is_fallback and (m.rgb_inputs or m.a_inputs)},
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


def print_info(path: str, as_json: bool, load_payloads: bool = True) -> dict:
    info = stage_info(path, load_payloads)
    console = Console()
    if as_json:
        print(json.dumps(info, indent=2))
        return info
    table = Table(title=path, show_header=False, title_justify="left")
    table.add_row("up axis / metersPerUnit", f"{info['up_axis']} / {info['meters_per_unit']}")
    table.add_row("cameras", ", ".join(info["cameras"]) or "none (the stage is framed)")
    table.add_row("lights", ", ".join(f"{x['path']} ({x['kind']})" for x in info["lights"]))
    if info["domes"]:
        table.add_row("domes", "\n".join(
            f"{d['path']}: {d['texture']} ({d['format']}, {d['resolution'][0]}x{d['resolution'][1]})"
            if d["texture"] else f"{d['path']}: uniform sky" for d in info["domes"]))
    table.add_row("materials", str(len(info["materials"])))
    if info["primvar_readers"]:
        table.add_row("primvar readers", "\n".join(
            f"{path}: " + ", ".join(f"{name} <- {pv}" for name, pv in inputs.items())
            for path, inputs in info["primvar_readers"].items()))
    table.add_row("meshes / instances", f"{info['meshes']} / {info['instances']}")
    table.add_row("triangles drawn", f"{info['triangles']:,}")
    table.add_row("point instancers", ", ".join(f"{x['path']} ({x['instances']})"
                                                for x in info["instancers"]) or "none")
    rs = info["render_settings"]
    table.add_row("render settings", "none" if rs is None else
                  f"{rs['path']}: {', '.join(p['name'] for p in rs['products']) or 'no products'}")
    table.add_row("skipped / warnings", "\n".join(info["skipped"]) or "nothing")
    console.print(table)
    return info
