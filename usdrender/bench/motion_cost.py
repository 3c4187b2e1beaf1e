"""What the motion AOV costs, for `usdrender bench frame --motion`: the motion pass and the
G-buffer pass run alternately on one graph that asks for motion (usdrender.bench.alternation's
alternating runs); the scene read at the shutter's close beside the frame's own read, with the
static-mesh cache warm as a frame range has it, and matched against it; and the pipeline's own
graph, which does not ask for motion, where the pass is culled."""

from __future__ import annotations

import time

from usdrender.bench.alternation import alternation

FRAME, CLOSE = 1.0, 2.0  # the frame and the shutter's close one frame on (no shutter authored)


def _extract_ms(session, timecode, **options) -> tuple[float, object]:
    start = time.perf_counter()
    scene = session.extract(timecode, **options)
    return (time.perf_counter() - start) * 1000.0, scene


def motion_cost(timing, pipeline, frames: int, base_passes: dict[str, float]) -> dict | None:
    """Medians over alternating runs; None when the pipeline has no motion pass. ``base_passes``:
    the pass milliseconds of the pipeline's graph without the motion AOV."""
    from pxr import Usd

    from usdrender.scene.motion import blur_scales, match_motion

    session = timing.session
    frame_ms, frame = _extract_ms(session, Usd.TimeCode(FRAME))  # the cache is warm already
    close_ms, close = _extract_ms(session, Usd.TimeCode(CLOSE), velocity_base=Usd.TimeCode(FRAME))
    start = time.perf_counter()
    motion = match_motion(frame, None, close, (0.0, 1.0), blur_scales(session.stage, frame,
                                                                      Usd.TimeCode(FRAME)))
    match_ms = (time.perf_counter() - start) * 1000.0
    with alternation(timing, pipeline, ["motion"], "motion", frames) as run:
        if run is None:
            return None
        return {
            **run.figures("motion", base_passes),
            "extract_frame_ms": frame_ms,
            "extract_close_ms": close_ms,
            "extract_ratio": close_ms / frame_ms if frame_ms > 0 else None,
            "match_ms": match_ms,
            "moving_meshes": motion.moving(),
            "meshes": len(frame.meshes),
        }


def describe(cost: dict) -> str:
    return (f"motion pass: {cost['motion_pass_ms']:.1f} ms = {cost['motion_ratio']:.2f} x the "
            f"{cost['reference_pass']} pass's {cost['reference_pass_ms']:.1f} (fastest runs "
            f"{cost['fastest_ratio']:.2f} x, {cost['runs']} runs each); the scene at the close "
            f"{cost['extract_close_ms']:.0f} ms = {cost['extract_ratio']:.2f} x the frame's "
            f"{cost['extract_frame_ms']:.0f} ms, matched in {cost['match_ms']:.1f} ms "
            f"({cost['moving_meshes']} of {cost['meshes']} meshes move); not requested: "
            f"{cost['not_requested_ms']:.1f} ms ({'culled' if cost['culled_when_not_requested'] else 'ran'})")
