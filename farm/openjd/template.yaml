# S(wi)SS for Blender: an Open Job Description job (jobtemplate-2023-09, what AWS Deadline Cloud runs).
# Three steps: the prepass per chunk of frames (CPU), the render per chunk from those prepass caches
# (it may run on other, e.g. GPU, hosts), then a check of every frame that writes the regrade inputs.
# Run locally:   openjd run farm/openjd/template.yaml --step Verify --run-dependencies -p file://farm/openjd/parameter_values.yaml -p BlendFile=/abs/shot.blend ...
# Submit:        deadline bundle submit farm/openjd   (docs/batch.md §5)
specificationVersion: jobtemplate-2023-09
name: S(wi)SS render
description: Per-frame S(wi)SS prepass, render from the prepass caches, then every frame verified.
parameterDefinitions:
- name: BlendFile
  type: PATH
  objectType: FILE
  dataFlow: IN
  description: The .blend to render (absolute path).
- name: OutputDir
  type: PATH
  objectType: DIRECTORY
  dataFlow: OUT
  description: Frames go to OutputDir/frames, the prepass caches to OutputDir/prepass.
- name: SwissSSSDir
  type: PATH
  objectType: DIRECTORY
  dataFlow: IN
  description: The S(wi)SS repository on the render hosts (its tools/swiss_render.py runs the tasks).
- name: FrameStart
  type: INT
  default: 1
- name: FrameEnd
  type: INT
  default: 1
- name: ChunkSize
  type: INT
  default: 1
  minValue: 1
  description: Frames per task.
- name: Launcher
  type: STRING
  default: blender
  allowedValues: [blender, python]
  description: blender = a Blender executable (-b FILE --python-exit-code 1 -P script --); python = a Python with the bpy module.
- name: Executable
  type: STRING
  default: blender
  description: The blender executable, or the Python that has the bpy module.
- name: CheckPython
  type: STRING
  default: python3
  description: A Python with numpy and the OpenEXR module, for the Verify step.
- name: PrepassSamples
  type: INT
  default: 16
  minValue: 1
  maxValue: 4096
- name: MaxSamples
  type: INT
  default: 400000
  minValue: 100
steps:
- name: Prepass
  parameterSpace:
    taskParameterDefinitions:
    - name: ChunkStart
      type: INT
      range: "{{Param.FrameStart}}-{{Param.FrameEnd}}:{{Param.ChunkSize}}"
  script:
    actions:
      onRun:
        command: bash
        args: ["{{Task.File.Run}}", "--prepass-only", "--out", "{{Param.OutputDir}}/prepass",
               "--prepass-samples", "{{Param.PrepassSamples}}", "--max-samples", "{{Param.MaxSamples}}"]
    embeddedFiles:
    - name: Run
      type: TEXT
      data: &chunk |
        # swiss_render for this task's frames; its exit status is the task's (0 done, 1 a frame failed, 2 bad input)
        set -euo pipefail
        start={{Task.Param.ChunkStart}}
        end=$(( start + {{Param.ChunkSize}} - 1 ))
        if [ "$end" -gt {{Param.FrameEnd}} ]; then end={{Param.FrameEnd}}; fi
        script='{{Param.SwissSSSDir}}/tools/swiss_render.py'
        if [ '{{Param.Launcher}}' = blender ]; then
          exec '{{Param.Executable}}' -b '{{Param.BlendFile}}' --python-exit-code 1 -P "$script" -- --frames "$start-$end" "$@"
        else
          exec '{{Param.Executable}}' "$script" '{{Param.BlendFile}}' --frames "$start-$end" "$@"
        fi
- name: Render
  dependencies:
  - dependsOn: Prepass
  parameterSpace:
    taskParameterDefinitions:
    - name: ChunkStart
      type: INT
      range: "{{Param.FrameStart}}-{{Param.FrameEnd}}:{{Param.ChunkSize}}"
  script:
    actions:
      onRun:
        command: bash
        # the same surface-sample budget as the Prepass step: the caches hold one value per query point
        args: ["{{Task.File.Run}}", "--from-prepass", "{{Param.OutputDir}}/prepass", "--out", "{{Param.OutputDir}}/frames",
               "--max-samples", "{{Param.MaxSamples}}"]
    embeddedFiles:
    - name: Run
      type: TEXT
      data: *chunk
- name: Verify
  dependencies:
  - dependsOn: Render
  script:
    actions:
      onRun:
        command: "{{Param.CheckPython}}"
        args: ["{{Param.SwissSSSDir}}/tools/swiss_verify.py", "{{Param.OutputDir}}/frames",
               "--frames", "{{Param.FrameStart}}-{{Param.FrameEnd}}", "--blend", "{{Param.BlendFile}}"]
