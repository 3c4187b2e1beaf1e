"""`--junit FILE`: one JUnit test case per AOV, so CI systems (GitLab, Jenkins, GitHub
reporters) list every AOV with its verdict. The layout is the common Ant/Jenkins schema:
<testsuites><testsuite><testcase><failure|error|skipped/>."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from usdrender.compare.core import Summary
from usdrender.errors import InputError, UnusableInputError
from usdrender.output.files import Staging, check_output_dir

SUITE = "usdrender compare"


def junit_xml(summary: Summary) -> bytes:
    cases = []
    failures = errors = skipped = 0
    for r in sorted(summary.results, key=lambda r: r.name):  # stable order for CI diffs
        case = ET.Element("testcase", name=r.name, classname=f"usdrender.compare.{r.kind or 'file'}",
                          time=f"{r.seconds:.3f}")
        code = r.exit_code(summary.warn_as_error)
        if r.status == "unreadable":
            errors += 1
            ET.SubElement(case, "error", message=r.message, type="unreadable").text = r.message
        elif r.status in ("missing", "unmatched", "skipped"):
            skipped += 1
            ET.SubElement(case, "skipped", message=f"{r.status}: {r.message}")
        elif code >= 2:
            failures += 1
            ET.SubElement(case, "failure", message=r.message, type=r.status).text = r.message
        if r.metrics is not None:
            m = r.metrics
            out = (f"status {r.status}; mean_abs {m.mean_abs:.6g}; rms {m.rms:.6g}; max_abs {m.max_abs:.6g}; "
                   f"psnr {'inf' if m.psnr is None else f'{m.psnr:.3f}'}; fail {m.fail_percent:.4g}%; "
                   f"warn {m.warn_percent:.4g}%; flip_mean {m.flip_mean}; non-finite {m.nonfinite_pixels}")
            ET.SubElement(case, "system-out").text = out
        cases.append(case)
    attrs = {"name": SUITE, "tests": str(len(cases)), "failures": str(failures), "errors": str(errors),
             "skipped": str(skipped), "time": f"{sum(r.seconds for r in summary.results):.3f}"}
    root = ET.Element("testsuites", attrs)
    suite = ET.SubElement(root, "testsuite", attrs)
    ET.SubElement(ET.SubElement(suite, "properties"), "property", name="reference", value=str(summary.ref))
    suite.extend(cases)
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def write_junit(summary: Summary, path: str | Path) -> Path:
    """Missing or unmatched AOVs are skipped test cases, so the pair's absence is listed;
    the run's exit code (3) still fails the job."""
    path = Path(path)
    try:
        check_output_dir(path.parent if str(path.parent) else Path("."))
        with Staging(path.parent) as staging:
            staging.write_bytes(path.name, junit_xml(summary))
            staging.commit()
    except InputError as exc:  # compare's 2 means "the images differ": what cannot be written is 4
        raise UnusableInputError(str(exc)) from None
    return path
