"""tools/bench_accuracy.py --chart: the speed-against-accuracy chart of issue 15 item 5, drawn from a
stored CSV as written (no Blender render): the RMS over each region class and the median frame time."""
import csv
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COLUMNS = ["scene", "medium", "model", "thin_parts", "region", "pixels", "rel_rmse", "rel_rmse_noise_free",
           "ratio_r", "ratio_g", "ratio_b", "prepass_s", "render_s"]


def test_chart_from_a_stored_csv(tmp_path):
    rows = []
    # skin, QD, Thin Parts on: thin regions 0.03 and 0.04 (RMS 3.54 %), thick 0.1 (10 %), frames 1+1, 2+1, 4+1 s
    for scene, region, err, prepass in (("plate", "whole", 0.03, 1.0), ("bowl", "whole", 0.04, 2.0),
                                        ("sphere", "whole", 0.10, 4.0), ("sphere", "r 10 mm", 0.5, 4.0)):
        rows.append(dict(scene=scene, medium="skin", model="QD", thin_parts="on", region=region, pixels=10,
                         rel_rmse=err, rel_rmse_noise_free=err, ratio_r=1, ratio_g=1, ratio_b=1,
                         prepass_s=prepass, render_s=1.0))
    path = tmp_path / "accuracy.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    result = subprocess.run([os.path.join("tools", "bench_accuracy.py"), "--chart", str(path), "--out", str(tmp_path)],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "skin QD thin_parts=on: 3.00 s per frame, thin regions 3.5 %, thick 10.0 %" in result.stdout
    assert (tmp_path / "accuracy_chart.png").stat().st_size > 10_000


def test_chart_refuses_a_csv_without_render_times(tmp_path):
    path = tmp_path / "old.csv"
    path.write_text("scene,medium,model,thin_parts,region,rel_rmse_noise_free,prepass_s\nplate,skin,QD,on,whole,0.1,1\n")
    result = subprocess.run([os.path.join("tools", "bench_accuracy.py"), "--chart", str(path), "--out", str(tmp_path)],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode != 0
    assert "no rows with render times" in result.stdout + result.stderr


def test_radial_shapes_as_written():
    """tools/bench_accuracy.py --radial-shapes (docs/accuracy.md §6's table of radial shapes) runs as
    written: one row per albedo and thickness, the multipole's shapes no worse than the semi-infinite
    shape on either face wherever that one is off by more than the tallies' noise (3 %)."""
    result = subprocess.run([os.path.join("tools", "bench_accuracy.py"), "--radial-shapes"],
                            cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    rows = [line.split("|")[1:-1] for line in result.stdout.splitlines() if line.startswith("| 0.")]
    assert len(rows) == 15, result.stdout
    for row in rows:
        lit_now, lit, far_now, far = (float(v.strip().rstrip("%")) for v in row[2:6])
        assert lit_now <= 3.0 or lit < lit_now, row
        assert far_now <= 3.0 or far < far_now, row


def test_chart_from_several_csvs(tmp_path):
    """Runs of other models or options (two bench_accuracy.py runs) drawn on one chart: each CSV's
    points, as if from one run."""
    paths = []
    for model, err in (("QD", 0.05), ("DIPOLE", 0.2)):
        path = tmp_path / "{}.csv".format(model)
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, COLUMNS)
            writer.writeheader()
            writer.writerow(dict(scene="plate", medium="marble", model=model, thin_parts="auto", region="whole",
                                 pixels=10, rel_rmse=err, rel_rmse_noise_free=err, ratio_r=1, ratio_g=1, ratio_b=1,
                                 prepass_s=2.0, render_s=1.0))
        paths.append(str(path))
    result = subprocess.run([os.path.join("tools", "bench_accuracy.py"), "--chart", *paths, "--out", str(tmp_path)],
                            cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "marble QD thin_parts=auto: 3.00 s per frame, thin regions 5.0 %" in result.stdout
    assert "marble DIPOLE thin_parts=auto: 3.00 s per frame, thin regions 20.0 %" in result.stdout
