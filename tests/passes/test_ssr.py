"""Screen-space reflections against a brute-force CPU reflection trace over the same depth
buffer: a mirror floor under coloured boxes; Fresnel strength; roughness cut-off."""

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.post_reference import brute_force_reflections
from helpers.scenes_post import SUN, cube, look_at_camera, materials, quad
from helpers.stages import write_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")
EYE = np.array([0.0, 2.2, 6.0])


def _stage(folder, floor: dict):
    rough = {"roughness": 0.9}
    body = (look_at_camera(EYE, (0, 0.5, 0), focal=30) + SUN
            + materials(Floor=floor, Red={"diffuseColor": "(0.9, 0.1, 0.1)", **rough},
                        Green={"diffuseColor": "(0.1, 0.8, 0.2)", **rough},
                        Blue={"diffuseColor": "(0.1, 0.2, 0.9)", **rough})
            + quad("Floor", [(-4, 0, -4), (-4, 0, 4), (4, 0, 4), (4, 0, -4)], "Floor")
            + cube("RedBox", (-1.2, 0.5, 0), 1.0, "Red") + cube("GreenBox", (1.0, 0.6, -0.8), 1.2, "Green")
            + quad("Wall", [(-4, 0, -3), (4, 0, -3), (4, 3, -3), (-4, 3, -3)], "Blue"))
    return write_stage(folder, body)


def _render(render_to, stage, *overrides, half=False):
    out, _ = render_to(stage, resolution="160x120",
                       overrides=["aovs=[ssr, lighting, transparent, position, normal, depth]",
                                  "output.exr_precision=float", "lighting.occlusion=null",
                                  "ssr.thickness=0.1", f"ssr.half_resolution={str(half).lower()}",
                                  *overrides])
    read = {name: channels_by_name(out / f"{name}.exr", ch) for name, ch in (
        ("ssr", ("R", "G", "B", "hit")), ("lighting", RGB), ("transparent", RGB),
        ("position", ("P.x", "P.y", "P.z")), ("normal", ("N.x", "N.y", "N.z")), ("depth", ("Z",)))}
    spec = oiio.ImageInput.open(str(out / "depth.exr")).spec()
    read["w2c"] = np.array(spec.getattribute("worldtocamera")).reshape(4, 4)
    read["w2ndc"] = np.array(spec.getattribute("worldtoNDC")).reshape(4, 4)
    return read


def _smoothstep(a, b, x):
    t = np.clip((x - a) / (b - a), 0, 1)
    return t * t * (3 - 2 * t)


def _floor(r):
    return (np.abs(r["position"][..., 1]) < 1e-3) & (r["depth"][..., 0] > 0)


def _interior(shape, margin=0.1):
    h, w = shape
    ys, xs = np.mgrid[0:h, 0:w]
    u, v = (xs + 0.5) / w, (ys + 0.5) / h
    return (u > margin) & (u < 1 - margin) & (v > margin) & (v < 1 - margin)


def _trace(r):
    """The CPU trace for every floor pixel: colour, hit mask, and the fades the pass should
    apply (screen edges, 10 % of the screen at the hit; rays toward the camera, view-space
    R.z from 0.5 to 0.9)."""
    floor = _floor(r)
    P, N = r["position"][floor].astype(np.float64), r["normal"][floor].astype(np.float64)
    colour, hit, hit_ndc = brute_force_reflections(P, N, EYE, r["depth"][..., 0].astype(np.float64),
                                                   r["w2ndc"], r["w2c"], r["lighting"], 20.0, 0.1)
    V = P - EYE
    V /= np.linalg.norm(V, axis=-1, keepdims=True)
    R = V - 2 * np.sum(V * N, -1, keepdims=True) * N
    edge = np.clip(np.minimum(hit_ndc, 1 - hit_ndc) / 0.1, 0, 1).prod(-1)
    fade = edge * (1 - _smoothstep(0.5, 0.9, (R @ r["w2c"][:3, :3])[:, 2]))
    return floor, colour, hit, fade, -V, N


@pytest.mark.parametrize("half", [False, True], ids=["full", "half"])
def test_mirror_floor_reflects_the_colours_the_cpu_trace_finds(render_to, stage_dir, half):
    r = _render(render_to, _stage(stage_dir, {"diffuseColor": "(1, 1, 1)", "metallic": 1,
                                              "roughness": 0}), half=half)
    floor, colour, hit, fade, _, _ = _trace(r)
    gpu = r["ssr"][floor]
    gpu_hit = gpu[:, 3] > 0.5
    agree = (gpu_hit == hit).mean()
    both = gpu_hit & hit
    err = np.abs(gpu[:, :3] - colour)[both]
    print(f"ssr half={half}: hit masks agree on {agree:.3f} of {floor.sum()} floor pixels; "
          f"colour MAE {err.mean():.4f}, {(err.max(-1) > 0.05).mean():.3f} off by > 0.05")
    # measured: full resolution 0.993 / 0.0014 / 0.012, half resolution (traced at 80x60 and
    # upsampled, so reflected edges soften) 0.972 / 0.0087 / 0.11
    mae_bound, off_bound = (0.025, 0.25) if half else (0.01, 0.05)
    assert hit.mean() > 0.3 and agree > 0.95
    assert err.mean() < mae_bound and (err.max(-1) > 0.05).mean() < off_bound
    # the expected colours at the expected pixels: red under the red box, green under the
    # green one, the blue wall elsewhere
    for channel, name in ((0, "red"), (1, "green"), (2, "blue")):
        others = np.delete(colour, channel, axis=-1).max(-1)
        mine = hit & (colour[:, channel] > np.maximum(2 * others, 0.05))
        assert mine.sum() > 40, name
        assert (gpu[mine][:, :3].argmax(-1) == channel).mean() > (0.85 if half else 0.95), name
    # a white metal mirror has F = 1: the reflection is added times the fades
    added = (r["transparent"] - r["lighting"])[floor]
    close = np.abs(added - fade[:, None] * gpu[:, :3]).max(-1) < 0.01
    assert close[both].mean() > (0.85 if half else 0.97) and (fade[both] < 0.9).sum() > 20


def test_dielectric_floor_reflects_with_schlick_fresnel(render_to, stage_dir):
    r = _render(render_to, _stage(stage_dir, {"diffuseColor": "(0.2, 0.2, 0.2)", "roughness": 0}))
    floor, _, hit, fade, V, N = _trace(r)
    gpu = r["ssr"][floor]
    keep = hit & (gpu[:, 3] > 0.5) & (fade > 0.999)
    assert keep.sum() > 500
    n_dot_v = np.sum(V * N, -1, keepdims=True)[keep]
    f0 = ((1 - 1.5) / (1 + 1.5)) ** 2
    fresnel = f0 + (1 - f0) * (1 - n_dot_v) ** 5
    added = (r["transparent"] - r["lighting"])[floor][keep]
    close = np.abs(added - fresnel * gpu[keep][:, :3]).max(-1) < 1e-3
    assert close.mean() > 0.98
    assert fresnel.min() < 0.08 and fresnel.max() > 0.3  # a real range of angles


def test_rough_floor_gets_no_reflection(render_to, stage_dir):
    r = _render(render_to, _stage(stage_dir, {"diffuseColor": "(1, 1, 1)", "metallic": 1,
                                              "roughness": 0.7}), "ssr.max_roughness=0.6")
    assert (r["ssr"][..., 3] == 0).all()
    np.testing.assert_array_equal(r["transparent"], r["lighting"])


def test_ssr_without_lighting_is_a_graph_error(tmp_path):
    from usdrender.errors import InputError
    from usdrender.pipeline import load_pipeline, resolve_pipeline_path

    text = resolve_pipeline_path("default").read_text()
    start = text.index("  - lighting:")
    end = text.index("  - ssr:")
    path = tmp_path / "p.yaml"
    path.write_text(text[:start] + text[end:])
    with pytest.raises(InputError) as info:
        load_pipeline(str(path))
    message = str(info.value)
    # ssr reads the previous pass's image by default (pipelines/default.yaml wires no source)
    assert ("passes[2].ssr: pass ssr reads the previous pass's image, which no earlier pass "
            "produces; add a pass that produces it (forward or lighting) before ssr") in message
    assert "p.yaml:" in message


def test_reflections_weigh_a_primvar_driven_specular_colour_like_the_constant(render_to, stage_dir):
    """specularColor from a UsdPrimvarReader goes through the extended G-buffer; the reflection's
    Fresnel weight must read it there, not the material's constant (the reader's fallback)."""
    floor = {"diffuseColor": "(0.2, 0.2, 0.2)", "roughness": 0, "useSpecularWorkflow": 1,
             "specularColor": "(0.6, 0.6, 0.6)"}
    for name in ("constant", "primvar"):
        (stage_dir / name).mkdir()
    constant = _render(render_to, _stage(stage_dir / "constant", floor))
    driven_floor = {k: v for k, v in floor.items() if k != "specularColor"}
    driven_floor["readers"] = {"specularColor": ("tint", "(0, 0, 0)")}
    path = _stage(stage_dir / "primvar", driven_floor)
    text = path.read_text().replace(
        'def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {',
        'def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {\n'
        '    color3f[] primvars:tint = [(0.6, 0.6, 0.6)] (interpolation = "constant")', 1)
    assert "primvars:tint" in text and "UsdPrimvarReader_float3" in text
    path.write_text(text)
    driven = _render(render_to, path)
    floor_px = _floor(constant) & (constant["ssr"][..., 3] > 0.5)
    assert floor_px.sum() > 500
    added = (constant["transparent"] - constant["lighting"])[floor_px]
    assert added.max() > 0.02  # the reflections are there and strong enough to compare
    np.testing.assert_allclose((driven["transparent"] - driven["lighting"])[floor_px], added, atol=2e-3)


def _reflected_edge_rows(added: np.ndarray, columns: range) -> tuple[np.ndarray, np.ndarray]:
    """Per column, the sub-pixel row where the reflection's lower edge crosses half its
    plateau (image rows top first: the mirror image of the wall's top edge is its lowest)."""
    xs, ys = [], []
    for x in columns:
        col = added[:, x]
        y = np.nonzero(col > 0.5 * col.max())[0].max()
        xs.append(x)
        ys.append(y + (col[y] - 0.5 * col.max()) / (col[y] - col[y + 1]))
    return np.array(xs), np.array(ys)


def test_reflected_edges_on_a_glossy_floor_are_lines_not_stair_steps(render_to, stage_dir):
    """A wall whose top edge slants, over a glossy metal floor: the edge's mirror image is a
    straight line in the image. Traced at half resolution, hits and misses meet in the trace
    grid's 2-pixel steps unless the composite filters them; filtered, the edge is a line."""
    body = (look_at_camera(EYE, (0, 0.5, 0), focal=30) + SUN
            + materials(Floor={"diffuseColor": "(1, 1, 1)", "metallic": 1, "roughness": 0.3},
                        Wall={"diffuseColor": "(0, 0, 0)", "emissiveColor": "(1, 1, 1)"})
            + quad("Floor", [(-4, 0, -4), (-4, 0, 4), (4, 0, 4), (4, 0, -4)], "Floor")
            + quad("Wall", [(-4, 0, -3), (4, 0, -3), (4, 2.6, -3), (-4, 1.2, -3)], "Wall"))
    stage = write_stage(stage_dir, body)
    residuals = {}
    for radius in (0, 2):
        r = _render(render_to, stage, f"ssr.filter_radius={radius}", half=True)
        added = (r["transparent"] - r["lighting"]).mean(-1)
        xs, ys = _reflected_edge_rows(added, range(40, 120))  # the wall's reflection spans 25-135
        fit = np.polyfit(xs, ys, 1)
        residuals[radius] = np.sqrt(np.mean((ys - np.polyval(fit, xs)) ** 2))
        assert 0.1 < fit[0] < 0.25  # the slant is there
    # measured: 0.58 px unfiltered (the steps), 0.30 px filtered
    assert residuals[0] > 0.45 and residuals[2] < 0.35 and residuals[2] < 0.6 * residuals[0]
