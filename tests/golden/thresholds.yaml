# Thresholds for our own golden-image tests (tests/cli/test_goldens.py). The defaults already
# tolerate llvmpipe against GPU drivers (a few edge pixels, one 8-bit code value, one half ulp);
# these lines tighten what is exact by construction and say why.
material.exr:
  # roughness and metallic are copied from the material, never computed: any change is a bug
  # (edge pixels that rasterise differently still may differ, hence failpercent)
  fail: 1.0e-3
  warn: 1.0e-3
"*.png":
  # perceptual bound on the display image (wgpu's CI uses 0.015 to 0.02)
  flip_mean: 0.02
