# usdrender pipeline: the neutral look of a viewer, for comparing with Hydra Storm (usdview,
# usdrecord): forward shading with no AO, reflections or bloom, no tone-map curve (the OCIO view
# without one), the small ambient Storm's camera light carries, which keeps faces turned away
# from every light from going black, and no shadows: usdrecord's Storm draws none from the
# stage's UsdLux lights (the StandardShaderBall's RectLights, seen through its camera).
# tools/storm_fidelity.py renders with it.
extends: forward
override:
  forward: {ambient: [0.02, 0.02, 0.02], shadows: {enable: false}}
  transparent: {ambient: [0.02, 0.02, 0.02], shadows: {enable: false}}
  tonemap: {operator: none}
colour:
  view: Un-tone-mapped
