# usdrender pipeline: the default chain plus FXAA on the display image (beauty.png).
extends: default
insert_after:
  display:
    - fxaa:                 # Lottes' FXAA on the display-referred image
        edge_threshold: 0.125
        edge_threshold_min: 0.0312
        subpixel: 0.75
