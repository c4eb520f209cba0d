"""The Flamenco 3 job type (farm/flamenco/swiss_sss.js) compiled by node with Flamenco's job-compiler
globals stood in (``author.Task``, ``author.Command``, ``frameChunker``, ``path``): the tasks, their
dependencies and that every command line is one the S(wi)SS command lines accept. No Flamenco
Manager runs here (it is not installable from the package registries): docs/batch.md says so.
"""
import json
import os
import shutil
import subprocess

import pytest

from core import cli_args

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JOB_TYPE = os.path.join(ROOT, "farm", "flamenco", "swiss_sss.js")

HARNESS = r"""
const fs = require("fs"), vm = require("vm");
const tasks = [];
const context = {
  print: () => {},
  path: { join: (...parts) => parts.join("/") },
  // Flamenco's frameChunker: "1-3" in chunks of 2 -> ["1-2", "3"] (consecutive frames only here)
  frameChunker: (frames, size) => {
    const [a, b] = frames.split("-").map(Number), out = [];
    for (let s = a; s <= (b || a); s += size) { const e = Math.min(s + size - 1, b || a); out.push(s === e ? `${s}` : `${s}-${e}`); }
    return out;
  },
  author: {
    Task: (name, type) => ({ name, type, commands: [], deps: [],
      addCommand(c) { this.commands.push(c); }, addDependency(t) { this.deps.push(t.name); } }),
    Command: (type, params) => ({ type, params }),
  },
};
vm.createContext(context);
// node -e: process.argv = [node, job type file, settings JSON]
vm.runInContext(fs.readFileSync(process.argv[1], "utf8") + "\n;this.JOB_TYPE = JOB_TYPE; this.compileJob = compileJob;", context);
const job = { settings: JSON.parse(process.argv[2]), addTask(t) { tasks.push(t); } };
context.compileJob(job);
console.log(JSON.stringify({ settings: context.JOB_TYPE.settings.map(s => s.key),
  tasks: tasks.map(t => ({ name: t.name, type: t.type, deps: t.deps, commands: t.commands })) }));
"""


def compile_job(settings):
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the job type cannot be compiled here")
    result = subprocess.run([node, "-e", HARNESS, JOB_TYPE, json.dumps(settings)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_prepass_render_and_verify_tasks_with_their_dependencies(tmp_path):
    settings = {"frames": "1-3", "chunk_size": 2, "render_output_root": str(tmp_path / "job"),
                "swiss_sss_dir": ROOT, "prepass_samples": 8, "blendfile": str(tmp_path / "shot.blend")}
    (tmp_path / "shot.blend").write_bytes(b"")
    compiled = compile_job(settings)
    assert {"frames", "chunk_size", "render_output_root", "swiss_sss_dir", "blendfile"} <= set(compiled["settings"])
    tasks = {t["name"]: t for t in compiled["tasks"]}
    assert list(tasks) == ["prepass-1-2", "prepass-3", "render-1-2", "render-3", "verify"]
    assert tasks["render-1-2"]["deps"] == ["prepass-1-2"] and tasks["render-3"]["deps"] == ["prepass-3"]
    assert tasks["verify"]["deps"] == ["render-1-2", "render-3"]
    for name, task in tasks.items():
        (command,) = task["commands"]
        assert command["type"] == "blender-render" and command["params"]["blendfile"] == settings["blendfile"]
        args = command["params"]["args"]
        assert args[:3] == ["--python-exit-code", "1", "-P"] and args[4] == "--", args
        ours = [settings["blendfile"]] + args[5:]
        if name == "verify":
            assert args[3].endswith("tools/swiss_verify.py") and ours[1].endswith("/frames")
            continue
        assert args[3] == os.path.join(ROOT, "tools", "swiss_render.py")
        if name.startswith("render"):
            os.makedirs(os.path.join(settings["render_output_root"], "prepass"), exist_ok=True)
        parsed = cli_args.parse_args(ours)                  # the command line swiss_render will see
        assert parsed.frames == ([1, 2] if name.endswith("1-2") else [3])
        assert parsed.prepass_only == name.startswith("prepass")
        assert (parsed.from_prepass is not None) == name.startswith("render")


def test_a_chunk_size_below_one_is_refused(tmp_path):
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the job type cannot be compiled here")
    settings = {"frames": "1-3", "chunk_size": 0, "render_output_root": str(tmp_path), "swiss_sss_dir": ROOT,
                "prepass_samples": 8, "blendfile": "shot.blend"}
    result = subprocess.run([node, "-e", HARNESS, JOB_TYPE, json.dumps(settings)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode != 0 and "chunk_size must be at least 1" in result.stderr
