"""The UV route of the prepass (docs/prepass.md §6), bpy-free: results as images read through a UV map.

A mesh much coarser than the samples (vertex spacing > UV_COARSE sample spacings) would show the
SSS interpolated between its few vertices; with a UV map the results are also gathered at the
texel centres of one float image per component, which the node group reads through that map.
"""
import math

import numpy as np

UV_COARSE = 4.0        # a mesh whose vertex spacing exceeds this many sample spacings takes the UV route
UV_MIN_SIZE, UV_MAX_SIZE = 16, 2048
UV_TEXELS_PER_SPACING = 2.0   # texels per sample spacing: bilinear filtering of 1 texel/spacing blurred the edge


def uv_image_size(uv_triangles, world_triangles, spacing):
    """Texels per side so that a texel covers half a sample spacing on the surface (None when the
    UV map covers no area). uv_triangles (T, 3, 2), world_triangles (T, 3, 3)."""
    uv = np.asarray(uv_triangles, float)
    world = np.asarray(world_triangles, float)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    world_area = 0.5 * np.linalg.norm(np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0]), axis=1).sum()
    if not (uv_area > 1e-12 and world_area > 0 and spacing > 0):
        return None
    size = math.ceil(UV_TEXELS_PER_SPACING * math.sqrt(world_area / uv_area) / spacing)
    return int(min(max(size, UV_MIN_SIZE), UV_MAX_SIZE))


def uv_texels(uv_triangles, world_triangles, size, normal_triangles=None):
    """Rasterize UV triangles: (flat texel indices (K,), world positions (K, 3)) of the texel centres
    inside them (row 0 = v near 0, as Blender stores pixels). A texel inside several triangles
    (overlapping UVs) keeps the first. With ``normal_triangles`` (T, 3, 3), the corners' normals,
    a third array: the texels' interpolated unit normals (K, 3)."""
    uv = np.asarray(uv_triangles, float) * size - 0.5        # texel-centre coordinates
    world = np.asarray(world_triangles, float)
    corner_normals = None if normal_triangles is None else np.asarray(normal_triangles, float)
    indices, points, normals = [], [], []
    taken = np.zeros(size * size, bool)
    for t in range(len(uv)):
        a, b, c = uv[t]
        lo = np.maximum(np.floor(np.minimum(np.minimum(a, b), c)), 0).astype(int)
        hi = np.minimum(np.ceil(np.maximum(np.maximum(a, b), c)), size - 1).astype(int)
        if np.any(hi < lo):
            continue
        ys, xs = np.mgrid[lo[1]:hi[1] + 1, lo[0]:hi[0] + 1]
        p = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(float)
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        if abs(det) < 1e-12:
            continue
        l1 = ((p[:, 0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (p[:, 1] - a[1])) / det
        l2 = ((b[0] - a[0]) * (p[:, 1] - a[1]) - (p[:, 0] - a[0]) * (b[1] - a[1])) / det
        l0 = 1.0 - l1 - l2
        inside = (l0 >= -1e-9) & (l1 >= -1e-9) & (l2 >= -1e-9)
        flat = ys.ravel()[inside] * size + xs.ravel()[inside]
        fresh = ~taken[flat]
        flat = flat[fresh]
        taken[flat] = True
        w = np.stack([l0[inside][fresh], l1[inside][fresh], l2[inside][fresh]], axis=1)
        indices.append(flat)
        points.append(w @ world[t])
        if corner_normals is not None:
            normals.append(w @ corner_normals[t])
    if not indices:
        empty = (np.zeros(0, np.int64), np.zeros((0, 3)))
        return empty if corner_normals is None else empty + (np.zeros((0, 3)),)
    out = (np.concatenate(indices).astype(np.int64), np.concatenate(points))
    if corner_normals is None:
        return out
    normals = np.concatenate(normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return out + (np.where(length > 0, normals / np.where(length > 0, length, 1.0), 0.0),)


def uv_image(size, texels, values, dilate=2):
    """(size, size, 4) float32 RGBA image of per-texel values (alpha 1), grown ``dilate`` texels past
    the UV islands (each empty texel takes the mean of its filled neighbours) so that bilinear
    filtering at island borders does not mix in black."""
    image = np.zeros((size * size, 3), np.float64)
    filled = np.zeros(size * size, bool)
    image[texels] = values
    filled[texels] = True
    image, filled = image.reshape(size, size, 3), filled.reshape(size, size)
    for _ in range(dilate):
        total = np.zeros_like(image)
        count = np.zeros((size, size))
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)):
            shifted = np.roll(np.roll(image * filled[..., None], dy, axis=0), dx, axis=1)
            mask = np.roll(np.roll(filled, dy, axis=0), dx, axis=1)
            if dy == -1:
                shifted[-1], mask[-1] = 0, False
            if dy == 1:
                shifted[0], mask[0] = 0, False
            if dx == -1:
                shifted[:, -1], mask[:, -1] = 0, False
            if dx == 1:
                shifted[:, 0], mask[:, 0] = 0, False
            total += shifted
            count += mask
        grow = ~filled & (count > 0)
        image[grow] = total[grow] / count[grow][:, None]
        filled = filled | grow
    out = np.ones((size, size, 4), np.float32)
    out[..., :3] = image
    return out
