"""The sweep's index.html from a jinja2 template: the grid of every variant's AOVs, the sortable
timing table, click-to-enlarge and an A/B wipe of any two variants (self-contained apart from
the images)."""

from __future__ import annotations

import json
from pathlib import Path

from jinja2 import Environment, PackageLoader, select_autoescape


def write_index(path: Path, summary: dict, aovs: list[str], previews: dict) -> None:
    env = Environment(loader=PackageLoader("usdrender.sweep", "templates"),
                      autoescape=select_autoescape(["html", "j2"]))
    variants = []
    for r in summary["variants"]:
        sort = {k: (v if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v))
                for k, v in r["params"].items()}
        variants.append({**r, "sort": sort, "flip": r["compare"]["flip"],
                         "compare_status": r["compare"]["status"]})
    pass_names = list(dict.fromkeys(p for r in summary["variants"] for p in [*r["pass_ms"], *r["reused"]]))
    page = env.get_template("index.html.j2").render(
        stage_name=Path(summary["stage"]).name, pipeline=summary["pipeline"], keys=summary["keys"],
        baseline=summary["baseline"], variants=variants, aovs=aovs, previews=previews,
        pass_names=pass_names, exit_code=summary["exit_code"],
        previews_json=json.dumps(previews).replace("</", "<\\/"))
    from usdrender.output.files import Staging

    # under the partial name every output gets (a link planted there is not followed; a run
    # killed meanwhile leaves a file the next run removes)
    with Staging(path.parent) as staging:
        staging.write_bytes(path.name, page.encode())
        staging.commit()
