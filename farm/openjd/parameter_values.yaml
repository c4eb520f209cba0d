# Defaults for `deadline bundle submit farm/openjd` / `openjd run -p file://...`; the paths are set per shot.
parameterValues:
- name: FrameStart
  value: 1
- name: FrameEnd
  value: 3
- name: ChunkSize
  value: 2
- name: Launcher
  value: blender
- name: Executable
  value: blender
- name: PrepassSamples
  value: 16
