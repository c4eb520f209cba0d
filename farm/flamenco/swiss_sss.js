// SPDX-License-Identifier: GPL-3.0-or-later
// S(wi)SS for Blender: a Flamenco 3 job type. Put this file in the Manager's `scripts/` folder.
// Per chunk of frames a prepass task (swiss_render --prepass-only), then per chunk a render task
// from those caches (--from-prepass), then one task that verifies every frame and writes
// regrade_inputs.json (tools/swiss_verify.py). Every Blender call passes --python-exit-code 1
// (Blender exits 0 on a Python exception otherwise, and the task would count as done).
// The S(wi)SS repository must be reachable by the Workers (swiss_sss_dir); the extension installed
// in their Blender gives the verify task its OpenEXR module.
// Tested here: compileJob's tasks, commands and dependencies (tests/test_farm_flamenco.py, with
// Flamenco's globals stood in); not run on a Flamenco Manager (none can be installed here).

const JOB_TYPE = {
    label: "S(wi)SS Render",
    description: "S(wi)SS prepass and render as separate tasks, then every frame verified",
    settings: [
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frame range to render. Examples: '47', '1-30', '3, 5-10, 47-327'" },
        { key: "chunk_size", type: "int32", default: 1, propargs: { min: 1 }, visible: "submission",
          description: "Frames per prepass task and per render task" },
        { key: "render_output_root", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "Folder of the job: frames/ and prepass/ go in it" },
        { key: "swiss_sss_dir", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "The S(wi)SS repository as the Workers see it (tools/swiss_render.py runs the tasks)" },
        { key: "prepass_samples", type: "int32", default: 16, propargs: { min: 1, max: 4096 }, visible: "submission",
          description: "Cycles samples of the prepass bake" },
        { key: "blendfile", type: "string", required: true, description: "Path of the Blend file to render",
          visible: "web" },
    ],
};

function compileJob(job) {
    const settings = job.settings;
    if (!(settings.chunk_size >= 1)) {
        throw `chunk_size must be at least 1, not ${settings.chunk_size}`;
    }
    const root = settings.render_output_root;
    const prepassDir = path.join(root, "prepass");
    const framesDir = path.join(root, "frames");
    const swissRender = path.join(settings.swiss_sss_dir, "tools", "swiss_render.py");
    const swissVerify = path.join(settings.swiss_sss_dir, "tools", "swiss_verify.py");

    const blender = (name, type, script, args) => {
        const task = author.Task(name, type);
        task.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: settings.blendfile,
            args: ["--python-exit-code", "1", "-P", script, "--"].concat(args),
        }));
        return task;
    };

    const chunks = frameChunker(settings.frames, settings.chunk_size);
    const prepass = {};
    for (const chunk of chunks) {
        const task = blender(`prepass-${chunk}`, "blender", swissRender,
            ["--prepass-only", "--out", prepassDir, "--frames", chunk,
             "--prepass-samples", `${settings.prepass_samples}`]);
        job.addTask(task);
        prepass[chunk] = task;
    }
    const renders = [];
    for (const chunk of chunks) {
        const task = blender(`render-${chunk}`, "blender", swissRender,
            ["--from-prepass", prepassDir, "--out", framesDir, "--frames", chunk]);
        task.addDependency(prepass[chunk]);     // its frames' caches; other chunks render meanwhile
        job.addTask(task);
        renders.push(task);
    }
    const verify = blender("verify", "blender", swissVerify,
        [framesDir, "--frames", `${settings.frames}`, "--blend", settings.blendfile]);
    for (const task of renders) {
        verify.addDependency(task);
    }
    job.addTask(verify);
}
