"""Every `usdrender bench` command, one module each, and what only benchmarks use:

- ``frame``: `bench frame`, per-pass milliseconds of one render set-up (``shadowed_stage``: the
  scene of `bench frame --shadowed`; ``dome_cost``: the domes' share of the shading pass);
- ``scene``: `bench scene`, 1M triangles in meshes and instances;
- ``lights``: `bench lights`, every lighting mode on ``many_lights``'s generated field;
- ``batch``, ``sweep``, ``soak``: frame ranges as a farm runs them, a sweep against its variants
  alone, memory over a long range;
- ``compare``: `bench compare`, compare of a sweep variant's files with FLIP on every pair against
  FLIP where the pixel metrics leave the verdict open (``results``: the `--json` file).

The package is in the top ("commands") layer: it may import anything in usdrender, and nothing
outside it but usdrender/cli.py imports it. What a benchmark shares with `usdrender warmup` (open a
stage, upload it, build a graph and time its frames) is in usdrender/timed_frames.py."""
