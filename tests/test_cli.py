"""Frame.save: formats without alpha and atomic writes."""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest
from PIL import Image

import lic3d


# -- Frame.save ------------------------------------------------------------------------------------
def _half_transparent() -> lic3d.Frame:
    pixels = np.zeros((4, 6, 4), np.float32)
    pixels[:, :3] = (1.0, 0.0, 0.0, 1.0)  # left half opaque red, right half transparent
    return lic3d.Frame(pixels)


def test_frame_save_keeps_alpha_where_the_format_has_it(tmp_path):
    frame = _half_transparent()
    for name in ("x.png", "x.tif", "x.TIFF"):
        frame.save(tmp_path / name)
        with Image.open(tmp_path / name) as image:
            assert image.mode == "RGBA"
            np.testing.assert_array_equal(np.asarray(image), frame.rgba)
    frame.save(tmp_path / "w.webp", lossless=True)  # Pillow keywords pass through
    with Image.open(tmp_path / "w.webp") as image:
        assert image.mode == "RGBA"
        np.testing.assert_array_equal(np.asarray(image)[..., 3], frame.rgba[..., 3])


def test_frame_save_composites_where_the_format_has_no_alpha(tmp_path):
    frame = _half_transparent()
    frame.save(tmp_path / "x.jpg", quality=100, subsampling=0)
    frame.save(tmp_path / "y.jpg", background="white", quality=100, subsampling=0)
    frame.save(tmp_path / "z.png", background="#0000ff")  # an explicit background: any format
    with Image.open(tmp_path / "x.jpg") as image:
        assert image.mode == "RGB" and image.format == "JPEG"
        np.testing.assert_allclose(np.asarray(image)[1, [0, 5]], [[255, 0, 0], [0, 0, 0]], atol=6)
    with Image.open(tmp_path / "y.jpg") as image:
        np.testing.assert_allclose(np.asarray(image)[1, 5], [255, 255, 255], atol=6)
    with Image.open(tmp_path / "z.png") as image:
        np.testing.assert_array_equal(
            np.asarray(image)[1, [0, 5]], [[255, 0, 0, 255], [0, 0, 255, 255]]
        )


def test_frame_save_format_keyword(tmp_path):
    _half_transparent().save(tmp_path / "x.data", format="jpeg")
    with Image.open(tmp_path / "x.data") as image:
        assert image.format == "JPEG" and image.mode == "RGB"


def test_frame_save_is_atomic(tmp_path, monkeypatch):
    """A save that fails half way (here: the disk fills up) leaves the old file as it was."""
    path = tmp_path / "x.png"
    path.write_bytes(b"the old image")

    def full_disk(self, fp, *args, **kwargs):
        fp.write(b"\x89PNG half an image")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Image.Image, "save", full_disk)
    with pytest.raises(OSError, match="No space left on device"):
        _half_transparent().save(path)
    assert path.read_bytes() == b"the old image"
    assert [p.name for p in tmp_path.iterdir()] == ["x.png"]


def test_frame_save_file_mode_and_symlinks(tmp_path):
    frame = _half_transparent()
    umask = os.umask(0o022)
    try:
        frame.save(tmp_path / "new.png")
        (tmp_path / "old.png").write_bytes(b"")
        (tmp_path / "old.png").chmod(0o640)
        frame.save(tmp_path / "old.png")
    finally:
        os.umask(umask)
    assert (tmp_path / "new.png").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "old.png").stat().st_mode & 0o777 == 0o640
    (tmp_path / "link.png").symlink_to(tmp_path / "old.png")
    frame.save(tmp_path / "link.png")
    assert (tmp_path / "link.png").is_symlink()
    with Image.open(tmp_path / "old.png") as image:
        assert image.size == (6, 4)
