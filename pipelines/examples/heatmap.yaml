# An example user pass: a false-colour map of the scene-linear luminance of the lit image, in
# stops from min_ev (blue) to max_ev (red), written as heatmap.exr; the beauty is unchanged.
extends: default
insert_after:
  lighting:
    - name: heatmap
      type: glsl
      shader: heatmap.frag
      inputs: {source: lighting}
      outputs: {out: {format: rgba16f}}
      uniforms: {min_ev: -6.0, max_ev: 2.0}
      aov: {name: heatmap, kind: colour}
      chain: false                        # a side view: ssr still reads the lighting
aovs: [heatmap, lighting]
