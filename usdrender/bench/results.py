"""What every benchmark does with its result: the JSON file `--json` names."""

from __future__ import annotations

import json
from pathlib import Path


def write_json(path: str | None, result: dict) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(result, indent=2))
