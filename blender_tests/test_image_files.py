"""The image files of the texture and render targets (addon/images.py): their
values made band by band of rows are those of one band, and a PNG's are the
sRGB encoding of the straight colour, computed here on its own."""

import importlib

import numpy as np
import pytest


@pytest.fixture
def images(extension):
    return importlib.import_module(f"{extension.__name__}.addon.images")


def _image(h=37, w=23):
    rng = np.random.default_rng(5)
    rgba = rng.uniform(-0.2, 1.4, (h, w, 4)).astype(np.float32)
    rgba[..., 3] = rng.uniform(0.0, 1.0, (h, w))
    rgba[::7, ::5, 3] = 0.0                                # uncovered pixels
    rgba[..., :3] *= rgba[..., 3:4]                        # premultiplied, as the targets store them
    rgba[3, 4, 0] = np.nan
    return rgba


@pytest.mark.parametrize("name, bits", [("a.png", 16), ("a.png", 8), ("a.exr", 16)])
def test_bands_of_rows_write_the_same_file_values(images, monkeypatch, tmp_path, name, bits):
    rgba = _image()
    images.write_rgba(str(tmp_path / ("one_" + name)), rgba, bits)
    monkeypatch.setattr(images, "BAND_PIXELS", 50)          # two rows of 23 pixels per band
    images.write_rgba(str(tmp_path / ("bands_" + name)), rgba, bits)
    one, bands = (images.read_rgba(str(tmp_path / (k + name))) for k in ("one_", "bands_"))
    np.testing.assert_array_equal(one, bands)
    assert one.shape == rgba.shape


def test_png_values_are_the_srgb_encoding_of_the_straight_colour(images, monkeypatch, tmp_path):
    rgba = _image()
    monkeypatch.setattr(images, "BAND_PIXELS", 50)
    images.write_rgba(str(tmp_path / "a.png"), rgba, 16)
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)             # the stored values, alpha not multiplied in
    got = np.asarray(oiio.ImageBuf(str(tmp_path / "a.png"), 0, 0, config).get_pixels(oiio.UINT16))[::-1]
    a = np.clip(rgba[..., 3:4].astype(np.float64), 0, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(a > 0, np.nan_to_num(rgba[..., :3].astype(np.float64)) / a, 0.0)
    c = np.clip(c, 0, 1)
    enc = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    want = np.round(np.concatenate([enc, a], axis=2) * 65535)
    # The file divides by alpha in float32, here in float64: one step apart at most.
    assert np.abs(got.astype(np.int64) - want).max() <= 1
    assert np.mean(got == want) > 0.99
