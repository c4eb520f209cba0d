"""Compositor node-group templates of S(wi)SS and their bpy-free twins.

* ``template`` (bpy-free): the declarative recombination template, the single source of truth for
  the passes the group reads, its components, panels, weights and tints.
* ``recombine`` (bpy): builds the "S(wi)SS Recombine" compositor group from the template and wires
  it into the scene's compositor (``build_compositor``).
* ``regrade`` (bpy-free, numpy + OpenEXR): the same recombination applied to a rendered EXR, as a
  command line (``python -m compositor_templates.regrade``, docs/compositing.md).

Nothing is imported here, so the bpy-free modules stay importable without Blender.
"""
