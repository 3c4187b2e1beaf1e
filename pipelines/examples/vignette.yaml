# An example user pass: a vignette drawn by a fragment shader of its own, after bloom, with no
# Python. `usdrender render STAGE -p pipelines/examples/vignette.yaml --set vignette.strength=0.8`
extends: default
insert_after:
  bloom:
    - name: vignette
      type: glsl
      shader: vignette.frag               # relative to this file
      inputs: {source: bloom}             # the samplers u_<port>
      outputs: {out: {format: rgba16f}}
      uniforms: {strength: 0.6}           # u_strength; a float because 0.6 is one
      aov: {name: vignette, kind: colour}
aovs: [vignette]
