# An example user pass: ink outlines where the depth or the normal changes, drawn by a compute
# shader over the tone-mapped image's source, from the G-buffer's depth and normals.
extends: default
insert_before:
  tonemap:
    - name: outline
      type: glsl
      compute: outline.comp
      workgroup: [8, 8]                   # the shader's local_size
      inputs:
        source: bloom
        depth: gbuffer.depth
        normal_material: gbuffer.normal_material
      outputs: {out: {format: rgba16f}}   # the image u_out
      uniforms: {depth_threshold: 0.02, normal_threshold: 0.3, ink: [0.0, 0.0, 0.0]}
      aov: {name: outline, kind: colour}
aovs: [outline, depth, normal]
