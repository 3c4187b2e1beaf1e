"""The YAML pipeline: inheritance (``extends``), --set overrides, validation whose errors name
file, line and key. Pure data: importable and usable without GL or USD; the frame graph makes
per-context pass instances from a pipeline's wiring."""

from usdrender.pipeline.load import load_pipeline, resolve_pipeline_path
from usdrender.pipeline.model import PassSpec, Pipeline
from usdrender.pipeline.schema import MAX_SIDE, PipelineFile, parse_resolution
from usdrender.pipeline.validate import pydantic_message

__all__ = ["MAX_SIDE", "PassSpec", "Pipeline", "PipelineFile", "load_pipeline", "parse_resolution",
           "pydantic_message", "resolve_pipeline_path"]
