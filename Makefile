# usdrender: `make render` and `make test` do all set-up on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: render test bench lint clean goldens fidelity-cycles

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

render: $(STAMP)
	$(BIN)/usdrender render scenes/default.usda -o out

test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --maxprocesses 4

bench: $(STAMP)
	mkdir -p out
	$(BIN)/usdrender bench frame --res 1920x1080 --json out/bench_frame_default.json
	$(BIN)/usdrender bench frame -p deferred_basic --ids --motion --res 1920x1080 --json out/bench_frame_deferred_basic.json
	$(BIN)/usdrender bench frame --glass --ids --res 1920x1080 --json out/bench_frame_glass.json
	$(BIN)/usdrender bench frame -p forward --res 1920x1080 --json out/bench_frame_forward.json
	$(BIN)/usdrender bench frame --shadowed --res 1920x1080 --json out/bench_frame_shadowed.json
	$(BIN)/usdrender bench dome --res 1920x1080 --json out/bench_dome.json
	$(BIN)/usdrender bench quality --res 1920x1080 --json out/bench_quality.json
	$(BIN)/usdrender bench scene --res 1920x1080 --json out/bench_scene.json
	$(BIN)/usdrender bench programs --res 960x540 --json out/bench_programs.json
	$(BIN)/usdrender bench lights --count 10,100,1000,10000 --res 1920x1080 --json out/bench_lights.json
	$(BIN)/usdrender bench lights --kinds sphere,rect,disk --count 1000,10000 --res 1920x1080 \
		--json out/bench_lights_area.json
	$(BIN)/usdrender bench batch --res 960x540 --frames 100 --json out/bench_batch.json
	$(BIN)/usdrender bench sweep --res 960x540 --json out/bench_sweep.json
	$(BIN)/usdrender bench compare --res 640x360 --json out/bench_compare.json
	$(BIN)/usdrender bench soak --frames 500 --res 320x180 --json out/bench_soak.json
	@if [ -n "$$USDRENDER_STORM_PYTHON" ]; then \
		$(BIN)/usdrender bench storm --res 960x540,1920x1080 --json out/bench_storm.json; \
	else echo "bench storm skipped: set USDRENDER_STORM_PYTHON to a bpy venv's python"; fi

# Re-render tests/golden and write review reports to out/goldens-review (docs/compare.md#goldens).
# Exits 1 when a golden changed, unless ACCEPT=1.
goldens: $(STAMP)
	$(BIN)/python tests/helpers/goldens.py $(if $(ACCEPT),--accept)

# usdrender, Storm and Cycles on tools/cycles_scenes (docs/fidelity.md); needs a venv with bpy.
# References are cached in out/cycles_fidelity/cache: a re-run renders only usdrender.
BPY_PYTHON ?= /work/.storm/bin/python
fidelity-cycles: $(STAMP)
	$(BIN)/python tools/cycles_fidelity.py out/cycles_fidelity --bpy-python $(BPY_PYTHON)

lint: $(STAMP)
	$(BIN)/ruff check usdrender tests

clean:
	rm -rf $(VENV) out
