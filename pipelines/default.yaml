# usdrender pipeline: the deferred path of the lecture this pipeline follows, with every
# post-processing pass. Every key is validated before any GL work; `usdrender render --set
# PASS.KEY=VALUE` overrides one, `usdrender passes` lists them all. Each pass reads the previous
# pass's image unless its `inputs:` say otherwise; other pipelines `extends: default`.
version: 1
resolution: [960, 540]

passes:
  - gbuffer: {}                       # depth32F + normal/material RGBA16UI + albedo/roughness RGBA16 (+ 3 targets a material may need)
  - ssao:
      method: ssao                    # hemisphere kernel (the lecture's); gtao: horizon-based
      radius: 0.5                     # world units
      bias: 0.025
      samples: 16
      power: 1.0
      blur_radius: 2                  # AO texels, depth- and normal-aware
      half_resolution: true           # AO at half resolution, upsampled by depth
  - lighting:
      shading_model: preview_surface  # or blinn_phong (the lecture's shader)
      mode: tiled                     # fullscreen, volumes, tiled or clustered: same image, other speed
      cutoff: 0.01                    # irradiance where a light's range ends (docs/many-lights.md)
      occlusion: ssao
      dome_occlusion:                 # the DomeLights occluded by the scene: shadow-mapped directions over the sky
        enable: true
        directions: 32
        size: auto                    # texels per side of each direction's map: auto follows the image, 64 to 256
        bounce: true                  # what hides the sky reflects the domes' light in its place (the first two bounces)
      indirect:                       # diffuse light's bounces: reflective shadow maps of the shadowed lights
        enable: true
        size: 16                      # texels per side of each light's map, one virtual point light each
        bounces: 4                    # the first from the maps, the later ones from surfels solved in numpy
        dome: true                    # the domes' light bounces too (the surfels see the sky; from the third bounce with dome_occlusion.bounce)
        surfels: 256                  # virtual point lights of the later bounces
        scale: 4                      # gathered at 1/4 of the resolution, upsampled by depth
  - ssr:                              # McGuire & Mara 2014 DDA over the depth buffer
      max_distance: 20.0              # world units
      thickness: 0.3                  # world units
      max_steps: 128
      stride: 1.0                     # traced texels per step (2 pixels at half resolution), jittered
      refine_steps: 4
      edge_fade: 0.1                  # fraction of the screen
      max_roughness: 0.6              # fades out from half of this
      half_resolution: true           # trace at half resolution, upsampled by depth
      filter_radius: 2                # trace texels averaged each side, wider with roughness (no stair-steps)
  - transparent:                      # forward-shaded opacity < 1, blended back to front
      dome_occlusion: {enable: true, bounce: true}  # the same maps as lighting's (same keys)
      indirect: {enable: true, bounces: 4, dome: true}  # the same virtual point lights, gathered per fragment
  - ids: {}                           # primId, instanceId, elementId, Cryptomatte: drawn only when asked for
  - motion: {}                        # motion vectors over the shutter: drawn (and extracted) only when asked for
  - bloom:                            # Jimenez 2014, energy-conserving, before tone mapping
      intensity: 0.04                 # fraction of the bright part spread
      threshold: 1.0                  # only what is brighter blooms (soft knee below it); 0: all of it
      firefly_filter: true            # a lone bright pixel blooms as its neighbourhood does
      knee: 0.5
      levels: 6
      radius: 1.0
  - tonemap:                          # its input is beauty.exr
      operator: reinhard              # L / (1 + L), per channel; `none` leaves it to the OCIO view
      exposure: 0.0                   # stops
  - display: {}                       # OpenColorIO display transform -> beauty.png

# AOVs written as <name>.exr besides beauty.exr and beauty.png
aovs: [depth, normal, albedo, material, position, lighting, ssao, ssr, bloom]

colour:
  config: null         # null: $OCIO, else the built-in ocio://default
  display: null        # null: the config's default display
  view: null           # null: the config's default view (its un-tone-mapped view after our tone map)
  working_space: Linear Rec.709 (sRGB)

output:
  exr_precision: half  # colour AOVs; depth and position are always float
  compression: zip
