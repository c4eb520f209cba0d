"""tools/bench_prepass.py with several Thin Parts options and --render-samples (docs/accuracy.md §6's
time per frame), started as written on a tiny frame: every option's prepass and render timed, the
time per frame their sum, the ratios to the first option printed."""
import json
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_time_per_frame_for_several_thin_parts_options_as_written():
    result = subprocess.run([os.path.join("tools", "bench_prepass.py"), "--size", "32", "--max-samples", "2000",
                             "--thin-parts", "off,slab", "--see-through", "off", "--render-samples", "1"],
                            cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    line = json.loads(result.stdout.strip().splitlines()[-1])
    off, slab = "off see-through off", "slab see-through off"
    assert line["render_samples"] == 1 and set(line["options"]) == {off, slab}
    for option, row in line["options"].items():
        assert row["thin_parts"] == option and row["render_s"] > 0
        assert abs(row["frame_s"] - (row["wall_s"] + row["render_s"])) < 1e-9
    # the rays inward are Thin Parts' (and See-Through's): none with both off
    assert "thickness_s" in line["options"][slab] and "thickness_s" not in line["options"][off]
    assert "median time per frame (prepass + render) per option (ratio to {}): {}".format(off, off) in result.stdout
    for bad, option in ((["--thin-parts", "on,thick"], "--thin-parts"), (["--see-through", "maybe"], "--see-through")):
        refused = subprocess.run([os.path.join("tools", "bench_prepass.py")] + bad,
                                 cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert refused.returncode == 2 and option in refused.stderr
