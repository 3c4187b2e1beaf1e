"""Pytest hooks and fixtures: the strict-shader setting, the shared assets' check, a render
helper. Helpers the tests import are in helpers/."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest
from helpers.assets import SHARED_ASSETS

# a uniform, texture or buffer name no shader declares is an error in the tests (a misspelling)
os.environ.setdefault("USDRENDER_STRICT_SHADERS", "1")
# llvmpipe without LLVM's optimization passes: the tests render a few thousand pixels per
# program and compile hundreds of programs, so compiling is most of their time. The pixels are
# the same (docs/testing.md); Mesa keys its shader cache by these flags, so a render outside the
# tests never gets these programs. GALLIVM_PERF= (empty) tests the optimized ones.
os.environ.setdefault("GALLIVM_PERF", "nopt")


def pytest_configure(config):
    """With PYTHONDONTWRITEBYTECODE set (as in this project's containers) no process writes the
    package's .pyc files, so each of the few hundred ``usdrender`` processes the suite starts
    compiled its ~140 modules from source again (about 0.3 s each). Compiled once here, before
    xdist starts its workers, every process loads them; __pycache__ is ignored by git."""
    if not sys.dont_write_bytecode or hasattr(config, "workerinput"):
        return
    import compileall

    spec = importlib.util.find_spec("usdrender")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        compileall.compile_dir(folder, quiet=2)  # an unwritable install is left as it is


def pytest_collection_modifyitems(config, items):
    """Tests marked ``assets`` need SHARED_ASSETS. Where it is missing: under CI (``$CI`` set)
    the run stops with one clear message, since CI must test them; elsewhere they are skipped
    with that message."""
    if SHARED_ASSETS.is_dir():
        return
    reason = (f"shared test assets not found at {SHARED_ASSETS}: put shared/ beside the checkout "
              "or set USDRENDER_SHARED_ASSETS")
    if os.environ.get("CI"):
        raise pytest.UsageError(reason)
    for item in items:
        if item.get_closest_marker("assets"):
            item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture
def stage_dir(tmp_path: Path) -> Path:
    return tmp_path


@pytest.fixture
def render_to(tmp_path: Path):
    """render_to(stage, **RenderRequest fields) -> (outdir, manifest)."""
    from usdrender.render import RenderRequest, render

    counter = {"n": 0}

    def run(stage, **kwargs):
        counter["n"] += 1
        outdir = tmp_path / f"out{counter['n']}"
        manifest = render(RenderRequest(stage=str(stage), outdir=str(outdir), **kwargs))
        return outdir, manifest

    return run


@pytest.fixture(autouse=True)
def _fresh_log():
    """Each test starts with no warnings given: a render's warn-once memory must not hide a
    later test's warning (the order of tests must not matter)."""
    from usdrender import log

    log.reset()


@pytest.fixture(autouse=True)
def _gl_tests_are_marked(request, monkeypatch):
    """A test that makes an OpenGL context in this process must be marked ``gl``, so that
    ``pytest -m "not gl"`` runs where there is no EGL (the marker cannot drift out of date)."""
    if request.node.get_closest_marker("gl"):
        return
    import moderngl

    def refuse(*args, **kwargs):
        pytest.fail(f"{request.node.nodeid} makes an OpenGL context: mark it pytest.mark.gl")

    monkeypatch.setattr(moderngl, "create_standalone_context", refuse)


@pytest.fixture(scope="session")
def dask_cluster():
    """A Dask LocalCluster of two worker processes on 127.0.0.1, for the tests that spread
    frames or variants over it."""
    import distributed

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
    yield cluster
    cluster.close()
