"""Figures and tables of the demo, from linear radiance read back from the renders' EXR files.

bpy-free (numpy + matplotlib): tools/demo.py renders, this module only draws. Every picture is the
linear render × one exposure, then the sRGB transfer curve (no tone curve, no clipping tricks), so
images of one figure — and of different figures — can be compared pixel for pixel. A tile whose
content is much dimmer than the beauty (a single component) is shown with a gain, and the gain is
printed in its title.
"""
import csv
import os

import numpy as np


def exposure_for(image, level=0.85, percentile=99.5):
    """The factor that puts the ``percentile`` of the image's luminance at ``level``."""
    luminance = luminance_of(image)
    high = float(np.percentile(luminance, percentile)) if luminance.size else 0.0
    return level / high if high > 0 and np.isfinite(high) else 1.0


def luminance_of(image):
    image = np.asarray(image, np.float64)
    return 0.2126 * image[..., 0] + 0.7152 * image[..., 1] + 0.0722 * image[..., 2]


def to_srgb(linear, exposure=1.0):
    """(H, W, 3) linear → display sRGB in [0, 1] (IEC 61966-2-1 transfer curve), clipped at 1."""
    x = np.clip(np.nan_to_num(np.asarray(linear, np.float64)[..., :3] * exposure), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def gain_for(image, exposure, reference_level):
    """A power-of-two gain that brings a dim tile's bright pixels near ``reference_level`` (≥ 1)."""
    high = float(np.percentile(luminance_of(image), 99.5)) * exposure
    if not np.isfinite(high) or high <= 0:
        return 1.0
    gain = 1.0
    while high * gain * 2 <= reference_level and gain < 1024:
        gain *= 2
    return gain


def save_png(path, linear, exposure):
    import matplotlib.image
    matplotlib.image.imsave(path, to_srgb(linear, exposure))
    return path


def crop(image, box):
    """box = (x0, y0, x1, y1) as fractions of the width/height, y from the top."""
    h, w = image.shape[:2]
    x0, y0, x1, y1 = box
    return image[int(round(y0 * h)):int(round(y1 * h)), int(round(x0 * w)):int(round(x1 * w))]


def grid(path, tiles, exposure, columns=None, title=None, auto_gain=False, tile_inches=2.2):
    """A labelled grid of images. tiles: [(label, linear (H, W, 3))]; returns the gains used."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = columns or len(tiles)
    rows = (len(tiles) + columns - 1) // columns
    aspect = tiles[0][1].shape[0] / tiles[0][1].shape[1]
    fig, axes = plt.subplots(rows, columns, figsize=(tile_inches * columns, tile_inches * aspect * rows + 0.45 * rows
                                                     + (0.3 if title else 0)), squeeze=False)
    gains = []
    for index, ax in enumerate(axes.flat):
        ax.set_axis_off()
        if index >= len(tiles):
            continue
        label, image = tiles[index]
        gain = gain_for(image, exposure, 0.85) if auto_gain else 1.0
        gains.append(gain)
        ax.imshow(to_srgb(image, exposure * gain), interpolation="nearest")
        if np.max(np.abs(image)) == 0:
            label += "\n(zero: not used)"
        elif gain != 1:
            label += "\n(shown ×{:g})".format(gain)
        ax.set_title(label, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=max(80, int(round(tiles[0][1].shape[1] / tile_inches))))
    plt.close(fig)
    return gains


def write_table(md_path, csv_path, columns, rows, title=None, notes=()):
    """The same rows as Markdown and CSV. columns: [(key, header)], rows: [dict]."""
    with open(csv_path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([key for key, _ in columns])
        for row in rows:
            writer.writerow([_plain(row.get(key, "")) for key, _ in columns])
    with open(md_path, "w") as f:
        if title:
            f.write("# {}\n\n".format(title))
        f.write("| " + " | ".join(header for _, header in columns) + " |\n")
        f.write("|" + "---|" * len(columns) + "\n")
        for row in rows:
            f.write("| " + " | ".join(_pretty(row.get(key, "")) for key, _ in columns) + " |\n")
        for note in notes:
            f.write("\n" + note + "\n")
    return md_path, csv_path


def _plain(value):
    return "{:.6g}".format(value) if isinstance(value, float) else value


def _pretty(value):
    if isinstance(value, float):
        return "{:.2f}".format(value) if abs(value) >= 0.01 or value == 0 else "{:.2g}".format(value)
    return str(value)


def head_regions(alpha):
    """{"whole", "ears", "face": masks} of the demo head on screen from a render's alpha (film
    transparent): ears the outer 30 % of the head's width, face the middle 40 %."""
    mask = alpha > 0.5
    cols = np.where(mask.any(axis=0))[0]
    x = (np.arange(alpha.shape[1]) - cols.min()) / max(1, cols.max() - cols.min())
    xx = np.broadcast_to(x, alpha.shape)
    return {"whole": mask, "ears": mask & ((xx < 0.15) | (xx > 0.85)), "face": mask & (np.abs(xx - 0.5) < 0.2)}


def all_finite(arrays):
    """Names of the arrays holding a NaN or an Inf (empty when all are finite)."""
    return [name for name, array in arrays.items() if not np.all(np.isfinite(array))]


def copy_figures(out_dir, docs_dir, names):
    import shutil
    os.makedirs(docs_dir, exist_ok=True)
    copied = []
    for name in names:
        source = os.path.join(out_dir, name)
        if os.path.isfile(source):
            shutil.copy(source, os.path.join(docs_dir, name))
            copied.append(name)
    return copied
