"""A validated pipeline as plain data: its settings and pass instances in order, made into GL
passes only by the frame graph. Pass types a pass ``requires`` (shadow maps, the domes' maps)
and the pipeline does not list are added here, so every wiring of the pipeline sees them."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field

from usdrender import log
from usdrender.errors import InputError, PassParamError
from usdrender.framegraph.wiring import Wiring, wire
from usdrender.passes import load_builtin
from usdrender.passes.base import REGISTRY, PassParams, RenderPass, SceneFeatures
from usdrender.pipeline.schema import PipelineFile


@dataclass
class PassSpec:
    """One validated pass instance: pure data, made into a GL pass by the graph."""

    name: str
    type_name: str
    params: PassParams
    inputs: dict[str, str] = field(default_factory=dict)  # ports the YAML wires explicitly
    location: tuple = ()  # document path of its parameters, for errors
    input_paths: dict[str, tuple] = field(default_factory=dict)
    added: bool = False  # added for a pass that requires it, not listed in the pipeline

    def instantiate(self) -> RenderPass:
        instance = REGISTRY[self.type_name](self.params.model_copy(), self.name)
        instance.wired = dict(self.inputs)
        return instance


class Pipeline:
    """A validated pipeline: settings plus its pass instances in order."""

    def __init__(self, source: str, spec: PipelineFile, passes: list[PassSpec], raw: dict,
                 locate: Callable[[tuple, str], InputError] | None = None):
        self.source, self.spec, self.raw = source, spec, raw
        self.passes = with_required_passes(passes)
        self._validated: Wiring | None = None
        # the file, line and key of a document path (Located.error), for errors found later
        self._locate = locate

    @classmethod
    def build(cls, passes: list[RenderPass], aovs: list[str] = (), source: str = "<code>",
              resolution: tuple[int, int] = (960, 540), inputs: list[dict] | None = None) -> Pipeline:
        """A pipeline made in code (benchmarks, tests) from pass instances."""
        raw = {"passes": [{p.type_name: p.params.model_dump()} for p in passes],
               "aovs": list(aovs), "resolution": list(resolution)}
        specs = [PassSpec(p.name, p.type_name, p.params, {**p.wired, **(inputs or [{}] * len(passes))[i]})
                 for i, p in enumerate(passes)]
        pipeline = cls(source, PipelineFile.model_validate(raw), specs, raw)
        _ = pipeline.validated_wiring  # raises WiringError on a broken chain
        return pipeline

    @property
    def digest(self) -> str:
        canonical = json.dumps(self.raw, sort_keys=True, separators=(",", ":"), default=str)
        return "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()

    def pass_named(self, name: str) -> PassSpec | None:
        """The instance called ``name``, else the first instance of the pass type ``name``."""
        return next((p for p in self.passes if p.name == name),
                    next((p for p in self.passes if p.type_name == name), None))

    def instances(self) -> list[RenderPass]:
        return [p.instantiate() for p in self.passes]

    def located(self, spec: PassSpec, error: PassParamError) -> InputError:
        """``error`` of pass ``spec``'s parameter, naming its file, line and key as the
        pipeline's own errors do."""
        if self._locate is None or spec.added:
            return InputError(f"{self.source}: {spec.name}.{'.'.join(map(str, error.key))}: "
                              f"{error.detail}")
        return self._locate(spec.location + error.key, error.detail)

    def wire(self, features: SceneFeatures | None = None, requested: list[str] | None = None) -> Wiring:
        """Every port bound for a scene with ``features`` (None: any scene), the passes no
        ``requested`` AOV needs culled (None: none culled)."""
        return wire(self.instances(), [p.inputs for p in self.passes], features, requested)

    @property
    def validated_wiring(self) -> Wiring:
        """The wiring for any scene, made once: what AOVs the pipeline offers, what it may
        allocate."""
        if self._validated is None:
            self._validated = self.wire()
        return self._validated

    @property
    def draws_transparent(self) -> bool:
        """A pass draws the transparent surfaces (else every pass draws them opaque)."""
        return any(REGISTRY[p.type_name].draws_transparent for p in self.passes)

    @property
    def tone_maps(self) -> bool:
        """True when a pass applies a tone curve (the OCIO view need not tone map again)."""
        return any(getattr(p, "tone_maps", False) for p in self.instances())




def with_required_passes(passes: list[PassSpec]) -> list[PassSpec]:
    """``passes`` with an instance of each pass type a pass ``requires`` added right before the
    first pass needing it (and, in turn, what an added pass requires, from the nearest earlier
    instance of its type). An instance the pipeline
    lists itself, earlier, serves every later pass; else added instances take their parameters
    from the pass needing them (``lighting.shadows`` sets the shadow maps'), and a later pass
    needing other parameters gets an instance of its own (``shadows_transparent``), wired to it."""
    load_builtin()  # the required types may not be loaded yet (a pipeline built in code)
    out = list(passes)
    for spec in passes:
        _add_required(out, spec)
    return out


def _add_required(out: list[PassSpec], spec: PassSpec) -> None:
    cls = REGISTRY[spec.type_name]
    for type_name in cls.requires:
        if not cls.reads_required(type_name, spec.params):
            continue
        position = out.index(spec)
        earlier = [p for p in out[:position] if p.type_name == type_name]
        listed = [p for p in earlier if not p.added]
        params = REGISTRY[type_name].Params.model_validate(
            cls.required_params(type_name, spec.params))
        same = [p for p in earlier if p.added and p.params == params]
        # an added pass takes the nearest earlier instance: added for the same consumer (the
        # dome_occlusion pass added for lighting reads the maps added for lighting)
        serving = ((earlier if spec.added else []) or listed or same or [None])[-1]
        if serving is None:
            _warn_second_instance(earlier, spec, type_name, params)
            taken = {p.name for p in out}
            name = type_name if type_name not in taken else f"{type_name}_{spec.name}"
            serving = PassSpec(name, type_name, params, added=True)
            # what it requires itself, it reads from where the pass needing it does (the
            # shadow mask: that pass's shadow maps)
            for port in REGISTRY[type_name].requires:
                if port in spec.inputs:
                    serving.inputs.setdefault(port, spec.inputs[port])
            out.insert(position, serving)
            _add_required(out, serving)
        if serving.name != type_name:  # the port's default finds an instance by its type name
            spec.inputs.setdefault(type_name, serving.name)


def _warn_second_instance(earlier: list[PassSpec], spec: PassSpec, type_name: str,
                          params: PassParams) -> None:
    """A pass needing a required pass with other parameters than the instance added for an
    earlier pass gets a second one, which costs as much again (a second set of shadow maps, or
    of the indirect light's maps): say so, naming the first differing keys, since an override
    of one pass's settings alone (``--set lighting.indirect.bounces=2``) does this."""
    added = [p for p in earlier if p.added]
    if not added:
        return
    first, mine = added[-1].params.model_dump(), params.model_dump()
    keys = [k for k in mine if mine[k] != first.get(k)][:3]
    differences = ", ".join(f"{k} {mine[k]!r} against {first.get(k)!r}" for k in keys)
    log.warn(f"pipeline: {spec.name} needs its own {type_name} pass ({differences}), which "
             f"costs as much again; give {spec.name} the same settings to share one")

