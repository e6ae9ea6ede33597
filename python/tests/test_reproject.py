# SPDX-License-Identifier: MIT OR Apache-2.0
"""visphere.Reprojector and visphere.View: every dtype and channel count, the maps through
cv2.remap, the command line's `rectify`, GPU against CPU, and bad pictures."""

import cv2
import numpy as np
import pytest
import visphere
from conftest import FISHEYE_TOML, picture

VIEW_TOML = """model = "universal"
k = 1.0
width = 320
height = 240
fov_deg = 100.0
yaw_deg = 20.0
"""


def fisheye():
    return visphere.Lens.universal(0.0, 640, 480, fov_deg=200.0)


def view():
    return visphere.View.rectilinear(320, 240, 100.0, yaw_deg=20.0)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_every_dtype_and_channel_count_comes_back_as_it_went_in(dtype, channels):
    rp = visphere.Reprojector(fisheye(), view(), background="black")
    image = picture(480, 640, channels, dtype)
    out = rp(image)
    assert out.dtype == dtype
    assert out.shape == ((240, 320) if channels == 1 else (240, 320, channels))
    # The channels are sampled alike: RGB is RGBA without alpha, gray is R of gray-as-RGB.
    if channels == 3:
        rgba = np.concatenate([image, np.full(image.shape[:2] + (1,), 1 if np.issubdtype(dtype, np.floating) else np.iinfo(dtype).max, dtype)], axis=2)
        np.testing.assert_array_equal(rp(rgba)[..., :3], out)
    if channels == 1:
        np.testing.assert_array_equal(rp(np.repeat(image[..., None], 3, axis=2))[..., 0], out)
        np.testing.assert_array_equal(rp(image[..., None]), out[..., None])


def test_sixteen_bit_and_float_agree():
    rp = visphere.Reprojector(fisheye(), view())
    as_float = picture(480, 640, 3, np.float32, seed=2)
    as_u16 = np.round(as_float * 65535).astype(np.uint16)
    np.testing.assert_allclose(rp(as_u16) / 65535.0, rp(as_float), atol=2e-5)


def test_float64_is_sampled_as_float32_and_comes_back_widened():
    """numpy's default float: rounded to float32 on the way in (the engine's precision), the
    float32 result widened exactly on the way out; values beyond float32's range are infinite."""
    rp = visphere.Reprojector(fisheye(), view(), background="black")
    as_f64 = picture(480, 640, 3, np.float64, seed=4) * 1.7 - 0.3
    out = rp(as_f64)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, rp(as_f64.astype(np.float32)).astype(np.float64))
    huge = as_f64.copy()
    huge[240, 320, 0] = 1e300
    assert np.isinf(rp(huge)).any() and not np.isinf(out).any()


def test_maps_through_cv2_remap_match_the_reprojector():
    rp = visphere.Reprojector(fisheye(), view(), interpolation="bilinear", background="black")
    map_x, map_y = rp.maps()
    assert map_x.shape == (240, 320) and map_x.dtype == np.float32 and map_y.shape == (240, 320)
    image = picture(480, 640, 4, np.uint8, seed=3)
    theirs = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 255))
    ours = rp(image)
    inside = (map_x >= 0) & (map_y >= 0) & (map_x <= 638) & (map_y <= 478)
    assert inside.mean() > 0.9
    difference = np.abs(ours.astype(int) - theirs.astype(int))[inside]
    # OpenCV interpolates with 5-bit fixed-point weights; visphere in f32 (its spec): 1-2 LSB.
    assert difference.max() <= 2, difference.max()
    nearest = visphere.Reprojector(fisheye(), view(), interpolation="nearest")
    theirs = cv2.remap(image, *nearest.maps(), cv2.INTER_NEAREST)
    # OpenCV's nearest rounds by its own rule at exact halves; elsewhere the same texel.
    assert (nearest(image)[inside] == theirs[inside]).all(axis=-1).mean() > 0.999


def test_matches_the_command_line(cli, tmp_path):
    (tmp_path / "fisheye.toml").write_text(FISHEYE_TOML)
    (tmp_path / "view.toml").write_text(VIEW_TOML)
    rgba = picture(480, 640, 4, np.uint8, seed=4)
    rgba[..., 3] = 255
    cv2.imwrite(str(tmp_path / "in.png"), cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA))
    cli.run("rectify", "--lens", "fisheye.toml", "--view", "view.toml", "--output-dir", "out", "in.png")
    from_cli = cv2.cvtColor(cv2.imread(str(tmp_path / "out" / "in.png"), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGRA2RGBA)
    rp = visphere.Reprojector(visphere.Lens.from_file(tmp_path / "fisheye.toml"), visphere.View.from_file(tmp_path / "view.toml"), device="cpu")
    np.testing.assert_array_equal(rp(rgba), from_cli)


def test_gpu_and_cpu_agree_within_one_lsb(device):
    image = picture(480, 640, 4, np.uint8, seed=5)
    on_cpu = visphere.Reprojector(fisheye(), view(), device="cpu")(image)
    here = visphere.Reprojector(fisheye(), view(), device=device)(image)
    assert np.abs(here.astype(int) - on_cpu.astype(int)).max() <= 1


def test_a_vector_map_lens_reprojects_on_each_device_as_its_lens_does(cli, fisheye_path, device):
    """A lens given as its baked map (a measured lens) reprojects on the GPU (the kernel reads the
    map) and on the CPU, within 1 LSB of the parametric lens's picture where both sample, into a
    turned pinhole and into the whole sphere (most of whose rays miss the lens)."""
    cli.run("bake", "--lens", fisheye_path, "--output", "map.exr")
    measured = visphere.Lens.from_file(cli.workdir / "map.exr")
    assert measured.model == "vector-map"
    parametric = visphere.Lens.from_file(fisheye_path)
    image = picture(480, 640, 4, np.uint8, seed=9)
    for target in [view(), visphere.View.equirectangular(256, 128)]:
        through_map = visphere.Reprojector(measured, target, background="black", device=device)(image)
        through_lens = visphere.Reprojector(parametric, target, background="black", device="cpu")(image)
        drawn = (through_map[..., 3] == 255) & (through_lens[..., 3] == 255)
        assert drawn.mean() > 0.2
        difference = np.abs(through_map.astype(int) - through_lens.astype(int))[drawn]
        assert np.percentile(difference, 99.9) <= 1, difference.max()


def test_non_contiguous_pictures_are_read_as_they_are():
    rp = visphere.Reprojector(fisheye(), view())
    image = picture(480, 640, 4, np.uint8, seed=6)
    wide = np.zeros((480, 1280, 4), np.uint8)
    wide[:, ::2] = image
    strided = wide[:, ::2]
    assert not strided.flags.c_contiguous
    np.testing.assert_array_equal(rp(strided), rp(image))
    bgr_view = image[..., 2::-1]  # a reversed channel view, as cv2 users make
    np.testing.assert_array_equal(rp(bgr_view), rp(np.ascontiguousarray(bgr_view)))
    # Fortran order (np.asfortranarray, arrays from column-major code): contiguous, but not in
    # rows, so read element by element (its buffer read as rows came out scrambled, silently).
    for channels in (1, 3, 4):
        for dtype in (np.uint8, np.uint16, np.float32):
            image = picture(480, 640, channels, dtype, seed=7)
            fortran = np.asfortranarray(image)
            assert fortran.flags.f_contiguous and not fortran.flags.c_contiguous
            np.testing.assert_array_equal(rp(fortran), rp(image))


def test_the_map_is_computed_once_and_pictures_do_not_change_it():
    rp = visphere.Reprojector(fisheye(), view())
    first = rp.maps()
    rp(picture(480, 640, 3, np.uint8))
    np.testing.assert_array_equal(first[0], rp.maps()[0])
    assert rp.source_size == (640, 480) and rp.output_size == (320, 240)
    assert rp.map_device in ("cpu", "gpu")


@pytest.mark.parametrize(
    "image, message",
    [
        (
            np.zeros((240, 320, 3), np.uint8),
            "image: 320x240 pixels, but the lens is 640x480 (a calibration made at another size of the "
            "same aspect: Lens.import_calibration(path, size=(320, 240)))",
        ),
        # Turned, or of another aspect: no advice to scale the calibration.
        (np.zeros((640, 480, 3), np.uint8), "480x640 pixels, but the lens is 640x480 (turned by 90° against the calibration"),
        (np.zeros((481, 640, 3), np.uint8), "640x481 pixels, but the lens is 640x480 (another aspect than the lens's"),
        (np.zeros((480, 640, 3), np.int32), "image: dtype int32, expected uint8, uint16, float32 or float64"),
        (np.zeros((480, 640), ">u2"), "image: dtype >u2 is in the other byte order: give it in this machine's"),
        (np.zeros((480, 640), ">f4"), 'image.astype(image.dtype.newbyteorder("="))'),
        (np.zeros((480, 640, 2), np.uint8), "image: shape [480, 640, 2], expected (H, W), (H, W, 3) or (H, W, 4)"),
        ([[1, 2], [3, 4]], "image: a numpy array, got list"),
    ],
)
def test_bad_pictures_name_the_argument(image, message):
    rp = visphere.Reprojector(fisheye(), view())
    with pytest.raises(visphere.InvalidInputError) as raised:
        rp(image)
    assert message in str(raised.value)


def test_options():
    image = picture(480, 640, 4, np.uint8)
    for interpolation in ("nearest", "bilinear", "bicubic", "lanczos3"):
        assert visphere.Reprojector(fisheye(), view(), interpolation=interpolation)(image).shape == (240, 320, 4)
    wide = visphere.View.rectilinear(320, 240, 170.0)
    for background, corner in (("white", [255] * 4), ((0.0, 0.0, 1.0), [0, 0, 255, 255]), ("#ff000080", [255, 0, 0, 128]), (None, [0] * 4)):
        out = visphere.Reprojector(visphere.Lens.universal(1.0, 640, 480, fov_deg=90.0), wide, background=background)(image)
        assert out[0, 0].tolist() == corner
    assert visphere.Reprojector(fisheye(), view(), supersample=2)(image).shape == (240, 320, 4)
    with pytest.raises(visphere.InvalidInputError, match="interpolation"):
        visphere.Reprojector(fisheye(), view(), interpolation="cubic-ish")
    with pytest.raises(visphere.InvalidInputError, match="background"):
        visphere.Reprojector(fisheye(), view(), background=(2.0, 0.0, 0.0))
    # Out of range, a negative number included (an OverflowError naming nothing, once).
    for factor in (0, -1, 9):
        with pytest.raises(visphere.InvalidInputError, match=f"supersample: {factor}, expected 1 to 8"):
            visphere.Reprojector(fisheye(), view(), supersample=factor)


def test_views():
    assert (visphere.View.equirectangular(800, 400).width, visphere.View.equirectangular(800, 400).height) == (800, 400)
    out = visphere.Reprojector(fisheye(), visphere.View.equirectangular(400, 200))(picture(480, 640, 3, np.uint8))
    assert out.shape == (200, 400, 3)
    # Re-distortion: a rectilinear picture seen through a calibrated fisheye lens.
    K = np.array([[200.0, 0, 319.5], [0, 200.0, 239.5], [0, 0, 1]])
    look = visphere.View.of_lens(visphere.Lens.from_opencv_fisheye(K, [0.05, -0.01, 0.0, 0.0], 640, 480))
    pinhole = visphere.Lens.universal(1.0, 640, 480, fov_deg=120.0)
    assert visphere.Reprojector(pinhole, look)(picture(480, 640, 1, np.uint8)).shape == (480, 640)
    turned = visphere.View.of_lens(pinhole, rotation=cv2.Rodrigues(np.array([0.0, 0.3, 0.0]))[0])
    np.testing.assert_allclose(turned.rotation, cv2.Rodrigues(np.array([0.0, 0.3, 0.0]))[0], atol=1e-15)
    np.testing.assert_allclose(view().rotation, cv2.Rodrigues(np.array([0.0, np.radians(20.0), 0.0]))[0], atol=1e-12)
    with pytest.raises(visphere.InvalidInputError, match="rotation: not a rotation matrix"):
        visphere.View.of_lens(pinhole, rotation=np.ones((3, 3)))
    with pytest.raises(visphere.LensError):
        visphere.View.rectilinear(320, 240, 190.0)
    # An infinite angle made a rotation of NaN (every ray of the view NaN), as a view file's
    # angle is refused.
    with pytest.raises(visphere.InvalidInputError, match="yaw_deg: inf: angles must be finite"):
        visphere.View.rectilinear(320, 240, 90.0, yaw_deg=float("inf"))
    with pytest.raises(visphere.InvalidInputError, match="roll_deg: NaN"):
        visphere.View.equirectangular(400, 200, roll_deg=float("nan"))
    # Sizes beyond visphere's pixel limit are refused before anything is allocated.
    for huge in (lambda: visphere.View.equirectangular(400_000, 200_000), lambda: visphere.View.rectilinear(200_000, 200_000, 90.0)):
        with pytest.raises(visphere.LensError, match="above visphere's limit"):
            huge()
    with pytest.raises(visphere.LensError, match="width"):
        visphere.View.equirectangular(0, 10)
    # Negative and beyond 32 bits: the same error for every view (View.rectilinear's was an
    # OverflowError naming nothing).
    for make in (visphere.View.equirectangular, lambda w, h: visphere.View.rectilinear(w, h, 90.0)):
        with pytest.raises(visphere.InvalidInputError, match="width: -1, expected a whole number of pixels"):
            make(-1, 10)
        with pytest.raises(visphere.InvalidInputError, match="height: 1099511627776 pixels, above visphere's limit"):
            make(10, 2**40)
