# usdrender pipeline: the default chain at quality settings: GTAO, full-resolution AO and SSR,
# 2x SSAA (every pass at twice the resolution, box-filtered down).
extends: default
ssaa: 2
override:
  ssao: {method: gtao, half_resolution: false}
  ssr: {max_steps: 256, stride: 2.0, half_resolution: false}
