"""The bpy-free core of S(wi)SS: everything that is not Blender-specific (docs/architecture.md).

Like ``profiles/`` (the physics, below it), nothing here imports ``bpy``, ``mathutils`` or
``bmesh``; ``tests/test_core_isolation.py`` imports every module with them blocked. The Blender
side (``swiss_sss_addon/``) adapts these plain functions to bpy data.

* ``contract``      the public names: layers, components, AOVs, attributes, tables
* ``errors``        the typed exceptions every layer raises and catches
* ``settings``      settings as plain data: defaults, validation, which components and layers are
                    on, a layer's mean free path
* ``medium``        a layer's coefficients from its settings (artist colour + radius inverted)
* ``presets``       artist and measured presets
* ``state``         what makes a table or a prepass stale (hashes of the inputs)
* ``lut_codec``     a profile table as the pixels of a float image and back
* ``prepass_math``  sample areas, spacing, front/back, quadrature and energy corrections, normals
* ``uv_route``      results as images through a UV map: image size, texels, island growth
* ``prepass_gather`` the gather of every component from the samples (orchestration of profiles.gather)
* ``exr``           multilayer EXR reading/writing, pass names, the prepass cache files
* ``recombine``     the recombination template of the compositor group (declarative)
* ``regrade``       that recombination applied to an EXR (command line)
* ``output``        output folders and frame file names of batch renders
* ``cli_args``      the batch command line's arguments

Nothing is imported here, so each module can be imported alone.
"""
