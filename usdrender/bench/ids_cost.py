"""What the ID and Cryptomatte AOVs cost, for `usdrender bench frame --ids`: the ids pass and
the G-buffer pass run alternately on one graph that asks for every ID AOV, so that both medians
see the same machine load (docs/benchmarks.md's target: <= 0.3 x the G-buffer pass); the
read-back, the SSAA resolve and Cryptomatte's ranking of each AOV apart; and the pipeline's own
graph, which does not ask for them, where the pass is culled."""

from __future__ import annotations

from usdrender.bench.alternation import alternation, timed_ms
from usdrender.output.supersample import resolve

ID_AOVS = ("primId", "instanceId", "elementId", "CryptoObject", "CryptoMaterial", "CryptoAsset")


def ids_cost(timing, pipeline, frames: int, base_passes: dict[str, float]) -> dict | None:
    """Medians over alternating runs; None when the pipeline has no ids pass. ``base_passes``:
    the pass milliseconds of the pipeline's graph without the ID AOVs."""
    with alternation(timing, pipeline, ID_AOVS, "ids", frames) as run:
        if run is None:
            return None
        run.graph.execute()  # every target as a full frame made it, for the read-back
        ssaa = pipeline.spec.ssaa
        readback = {}  # as a frame's writer reads them: the target once, then each AOV
        for name in ID_AOVS:
            filter_ = run.graph.aov_spec(name).resolve_filter
            readback[name] = timed_ms(lambda name=name, f=filter_: resolve(run.graph.read_aov(name), ssaa, f))
        return {
            **run.figures("ids", base_passes),
            "readback_ms": readback,
            "readback_total_ms": sum(readback.values()),
            "objects": len(run.node.instance.tables.prims),
        }


def describe(cost: dict) -> str:
    reads = ", ".join(f"{k} {v:.0f}" for k, v in cost["readback_ms"].items()) + \
        f" (total {cost['readback_total_ms']:.0f})"
    return (f"ids pass: {cost['ids_pass_ms']:.1f} ms = {cost['ids_ratio']:.2f} x the "
            f"{cost['reference_pass']} pass's {cost['reference_pass_ms']:.1f} (fastest runs "
            f"{cost['fastest_ratio']:.2f} x, {cost['runs']} runs each); read-back and resolve ms: "
            f"{reads}; not requested: {cost['not_requested_ms']:.1f} ms "
            f"({'culled' if cost['culled_when_not_requested'] else 'ran'})")
