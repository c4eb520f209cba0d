"""core.exr_plain, the prepass cache's own EXR codec, against the OpenEXR library: the library reads
what it writes (values, attributes, long names), it reads the library's uncompressed files, and it
refuses every other or damaged file with an ExrError naming the file."""
import os

import numpy as np
import pytest

from core import exr, exr_plain
from core.errors import ExrError

OpenEXR = pytest.importorskip("OpenEXR")


def channels(height=3, width=5, names=("a.R", "a.G", "b_long_component_name_over_31_bytes.B")):
    rng = np.random.default_rng(7)
    return {n: (rng.random((height, width)) * 10.0 ** rng.integers(-30, 30)).astype(np.float32) for n in names}


def test_the_openexr_library_reads_what_it_writes(tmp_path):
    path = str(tmp_path / "c.exr")
    data = channels()
    exr_plain.write(path, {"swiss_sss_hash": "abc123", "swiss_sss_vertices": 15, "note": "é ü"}, data)
    with OpenEXR.File(path, separate_channels=True) as handle:
        header = handle.header()
        assert header["swiss_sss_hash"] == "abc123" and header["swiss_sss_vertices"] == 15
        assert header["note"] == "é ü"
        read = {k: v.pixels for k, v in handle.channels().items()}
    assert sorted(read) == sorted(data)
    for name in data:
        np.testing.assert_array_equal(read[name], data[name])        # float32 bits, exactly
    assert not os.path.exists(path + ".partial.exr")


def test_it_reads_the_librarys_uncompressed_files(tmp_path):
    path = str(tmp_path / "lib.exr")
    data = channels(4, 7, ("x.R", "x.G", "y.B"))
    header = {"compression": OpenEXR.NO_COMPRESSION, "type": OpenEXR.scanlineimage, "swiss_sss_hash": "h"}
    with OpenEXR.File(header, {k: v.copy() for k, v in data.items()}) as handle:   # it wraps the values it is given
        handle.write(path)
    attributes, read = exr_plain.read(path)
    assert attributes["swiss_sss_hash"] == "h"
    for name in data:
        np.testing.assert_array_equal(read[name], data[name])


def test_other_and_damaged_files_are_refused_naming_the_file(tmp_path):
    good = str(tmp_path / "good.exr")
    exr_plain.write(good, {"k": 1}, channels(8, 16))
    size = os.path.getsize(good)
    zipped = str(tmp_path / "zip.exr")
    exr.write_layers(zipped, {"": np.ones((4, 4, 4), np.float32)})
    cases = {"truncated": lambda p: open(p, "r+b").truncate(size // 2),
             "header cut": lambda p: open(p, "r+b").truncate(60),
             "empty": lambda p: open(p, "wb").close(),
             "text": lambda p: open(p, "w").write("hello"),
             "garbage after the magic": lambda p: open(p, "wb").write(b"\x76\x2f\x31\x01" + bytes(range(256)) * 8)}
    for label, damage in cases.items():
        path = str(tmp_path / (label.replace(" ", "_") + ".exr"))
        with open(good, "rb") as source, open(path, "wb") as target:
            target.write(source.read())
        damage(path)
        with pytest.raises(ExrError, match=path):
            exr_plain.read(path)
    with pytest.raises(ExrError, match="compressed, not a S\\(wi\\)SS cache"):
        exr_plain.read(zipped)


def test_a_cache_round_trip_through_write_cache_and_read_cache(tmp_path):
    path = str(tmp_path / "obj" / "000007.exr")
    values = {"sss1_front": np.random.default_rng(1).random((2500, 3)).astype(np.float32),
              "sss3_back": np.zeros((2500, 3), np.float32)}
    exr.write_cache(path, values, "digest", 7)
    back = exr.read_cache(path, "digest", 2500)
    for name in values:
        np.testing.assert_array_equal(back[name], values[name])
    assert exr.read_cache(path, "another digest", 2500) is None
    with pytest.raises(ExrError, match="is for 2500 vertices, the mesh has 2499"):
        exr.read_cache(path, "digest", 2499)
