// SPDX-License-Identifier: MIT OR Apache-2.0
//! Pictures between numpy and the engine. A picture is (H, W) gray, (H, W, 3) or (H, W, 4) of
//! uint8, uint16, float32 or float64, and comes back with the same shape and dtype. A
//! C-contiguous RGBA8 array is sampled in place (its bytes are the packed layout,
//! [`visphere::picture::PackedRef`]); gray and RGB are expanded to RGBA once on the way in
//! (alpha opaque) and the channels dropped on the way out, and 16-bit and float pictures are
//! converted to the engine's RGBA f32 (16-bit scaled to [0, 1]; float64 rounded to the nearest
//! float32, beyond its range ±inf) and back (16-bit rounded, float64 widened exactly).

use numpy::{
    IntoPyArray, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArray, PyUntypedArrayMethods, dtype,
};
use pyo3::prelude::*;
use rayon::prelude::*;
use visphere::picture::{FloatImage, PackedImage, PackedRef, Picture};

use crate::errors::invalid;

/// A picture's element type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Depth {
    U8,
    U16,
    F32,
    /// numpy's default float: rounded to f32 on the way in, widened on the way out.
    F64,
}

/// A picture's shape: size and channels (1, 3 or 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shape {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) channels: usize,
}

/// A picture as the engine takes it.
pub(crate) enum PictureIn<'a> {
    /// 8-bit, borrowed from the array.
    Borrowed(PackedRef<'a>),
    /// 8-bit, packed from gray, RGB or a strided array.
    Packed(PackedImage),
    /// 16-bit (`Picture::Rgba16`) or float (`Picture::Float`).
    Float(Picture),
}

impl PictureIn<'_> {
    /// The 8-bit picture, where it is one.
    pub(crate) fn packed(&self) -> Option<PackedRef<'_>> {
        match self {
            PictureIn::Borrowed(p) => Some(*p),
            PictureIn::Packed(p) => Some(p.into()),
            PictureIn::Float(_) => None,
        }
    }
}

/// The depth and shape of `value`, a numpy array named `name`.
pub(crate) fn inspect(value: &Bound<'_, PyAny>, name: &str) -> PyResult<(Depth, Shape)> {
    let py = value.py();
    let array = value.cast::<PyUntypedArray>().map_err(|_| {
        invalid(
            name,
            format!(
                "a numpy array, got {}",
                value
                    .get_type()
                    .name()
                    .map_or("?".into(), |n| n.to_string())
            ),
        )
    })?;
    let descr = array.dtype();
    let depth = if descr.is_equiv_to(&dtype::<u8>(py)) {
        Depth::U8
    } else if descr.is_equiv_to(&dtype::<u16>(py)) {
        Depth::U16
    } else if descr.is_equiv_to(&dtype::<f32>(py)) {
        Depth::F32
    } else if descr.is_equiv_to(&dtype::<f64>(py)) {
        Depth::F64
    } else if descr.is_native_byteorder() == Some(false)
        && matches!((descr.kind(), descr.itemsize()), (b'u', 2) | (b'f', 4 | 8))
    {
        // '>u2', '>f4' (FITS files, some TIFF readers): say how to get the native order.
        return Err(invalid(
            name,
            format!(
                "dtype {descr} is in the other byte order: give it in this machine's, \
                 `image.astype(image.dtype.newbyteorder(\"=\"))`"
            ),
        ));
    } else {
        return Err(invalid(
            name,
            format!("dtype {descr}, expected uint8, uint16, float32 or float64"),
        ));
    };
    let shape = array.shape();
    let channels = match shape {
        [_, _] => 1,
        [_, _, c @ (1 | 3 | 4)] => *c,
        _ => {
            return Err(invalid(
                name,
                format!("shape {shape:?}, expected (H, W), (H, W, 3) or (H, W, 4)"),
            ));
        }
    };
    let side = |v: usize| u32::try_from(v).ok().filter(|v| *v > 0);
    let (Some(height), Some(width)) = (side(shape[0]), side(shape[1])) else {
        return Err(invalid(name, format!("shape {shape:?}: an empty picture")));
    };
    Ok((
        depth,
        Shape {
            width,
            height,
            channels,
        },
    ))
}

/// `array`'s buffer where it holds the elements in row-major (C) order. numpy's `as_slice`
/// also gives a Fortran-ordered array's buffer, whose order is column-major: read as rows, an
/// `np.asfortranarray` picture came out scrambled, silently.
pub(crate) fn row_major<'a, T: numpy::Element>(
    array: &'a PyReadonlyArrayDyn<'_, T>,
) -> Option<&'a [T]> {
    if !array.is_c_contiguous() {
        return None;
    }
    array.as_slice().ok()
}

/// Every texel of `array` (row-major RGBA, alpha `opaque` where the picture has none): from
/// its buffer where it is C-contiguous (in parallel), else element by element.
fn texels<T: Copy + Send + Sync + numpy::Element>(
    array: &PyReadonlyArrayDyn<'_, T>,
    shape: Shape,
    opaque: T,
) -> Vec<[T; 4]> {
    let channels = shape.channels;
    if let Some(values) = row_major(array) {
        return values
            .par_chunks_exact(channels)
            .map(|c| match channels {
                4 => [c[0], c[1], c[2], c[3]],
                3 => [c[0], c[1], c[2], opaque],
                _ => [c[0], c[0], c[0], opaque],
            })
            .collect();
    }
    let view = array.as_array();
    let (w, h) = (shape.width as usize, shape.height as usize);
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let at = |c: usize| {
                if view.ndim() == 3 {
                    view[[y, x, c]]
                } else {
                    view[[y, x]]
                }
            };
            out.push(match channels {
                4 => [at(0), at(1), at(2), at(3)],
                3 => [at(0), at(1), at(2), opaque],
                _ => [at(0), at(0), at(0), opaque],
            });
        }
    }
    out
}

/// `OutOfMemoryError` for `what` unless `bytes_a_pixel` for each of `width` x `height` pixels
/// can be had now: a copy of a picture passed in, probed before it is made, so that a picture
/// this process cannot hold again is an error, not the allocator's abort.
pub(crate) fn probe_pixels(
    width: u32,
    height: u32,
    bytes_a_pixel: u64,
    what: impl FnOnce() -> String,
) -> PyResult<()> {
    let pixels = u64::from(width) * u64::from(height);
    visphere::memory::ensure_available(visphere::memory::bytes_of(pixels, bytes_a_pixel), what)
        .map_err(crate::errors::to_py)
}

/// The numpy array `value` (already inspected) as the engine takes it. Holds a read borrow of
/// the array for as long as the result lives.
pub(crate) fn with_picture<R>(
    value: &Bound<'_, PyAny>,
    name: &str,
    (depth, shape): (Depth, Shape),
    use_it: impl FnOnce(PictureIn<'_>) -> PyResult<R>,
) -> PyResult<R> {
    let borrow = |e: numpy::BorrowError| invalid(name, format!("cannot be read: {e}"));
    // The copies a conversion makes, `bytes_a_pixel` in all: probed before them.
    let probe = |bytes_a_pixel: u64| {
        probe_pixels(shape.width, shape.height, bytes_a_pixel, || {
            format!(
                "{name}: converting its {}x{} pixels",
                shape.width, shape.height
            )
        })
    };
    match depth {
        Depth::U8 => {
            let array = value
                .cast::<PyArrayDyn<u8>>()?
                .try_readonly()
                .map_err(borrow)?;
            if shape.channels == 4
                && let Some(bytes) = row_major(&array)
                && let Ok(words) = bytemuck::try_cast_slice::<u8, u32>(bytes)
                && cfg!(target_endian = "little")
                && let Some(packed) = PackedRef::new(shape.width, shape.height, words)
            {
                return use_it(PictureIn::Borrowed(packed));
            }
            // RGBA texels, then packed.
            probe(8)?;
            let pixels = texels(&array, shape, u8::MAX)
                .into_par_iter()
                .map(u32::from_le_bytes)
                .collect();
            use_it(PictureIn::Packed(PackedImage {
                width: shape.width,
                height: shape.height,
                pixels,
            }))
        }
        Depth::U16 => {
            // RGBA u16 texels, then RGBA f32.
            probe(24)?;
            let pixels =
                converted_texels(value, name, shape, u16::MAX, |v| f32::from(v) / 65535.0)?;
            use_it(PictureIn::Float(Picture::Rgba16(FloatImage {
                width: shape.width,
                height: shape.height,
                pixels,
                unit_range: true,
            })))
        }
        Depth::F32 => {
            let array = value
                .cast::<PyArrayDyn<f32>>()?
                .try_readonly()
                .map_err(borrow)?;
            probe(16)?;
            use_it(PictureIn::Float(Picture::Float(FloatImage {
                width: shape.width,
                height: shape.height,
                pixels: texels(&array, shape, 1.0),
                unit_range: false,
            })))
        }
        Depth::F64 => {
            // RGBA f64 texels, then RGBA f32.
            probe(48)?;
            let pixels = converted_texels(value, name, shape, 1.0, |v: f64| v as f32)?;
            use_it(PictureIn::Float(Picture::Float(FloatImage {
                width: shape.width,
                height: shape.height,
                pixels,
                unit_range: false,
            })))
        }
    }
}

/// The RGBA f32 texels of `value`, a numpy array of `T` named `name` (inspected as `shape`): its
/// texels ([`texels`], alpha `opaque` where it has none), each value then converted by `to_f32`.
fn converted_texels<T: Copy + Send + Sync + numpy::Element>(
    value: &Bound<'_, PyAny>,
    name: &str,
    shape: Shape,
    opaque: T,
    to_f32: fn(T) -> f32,
) -> PyResult<Vec<[f32; 4]>> {
    let array = value
        .cast::<PyArrayDyn<T>>()?
        .try_readonly()
        .map_err(|e| invalid(name, format!("cannot be read: {e}")))?;
    Ok(texels(&array, shape, opaque)
        .into_par_iter()
        .map(|t| t.map(to_f32))
        .collect())
}

/// `channels` of every texel, flattened: the array handed back, reserved fallibly
/// (`OutOfMemoryError` where the process cannot have it).
fn keep<T: Copy>(
    texels: impl Iterator<Item = [T; 4]>,
    channels: usize,
    capacity: usize,
) -> PyResult<Vec<T>> {
    let mut out = Vec::new();
    let len = capacity * channels;
    out.try_reserve_exact(len).map_err(|_| {
        crate::errors::to_py(visphere::Error::OutOfMemory {
            what: format!("the result array of {capacity} pixels"),
            bytes: (len * size_of::<T>()) as u64,
        })
    })?;
    for t in texels {
        out.extend_from_slice(&t[..channels]);
    }
    Ok(out)
}

/// The numpy array of an 8-bit result with `channels` (1, 3 or 4): the packed buffer itself,
/// viewed as bytes, for RGBA.
pub(crate) fn packed_out<'py>(
    py: Python<'py>,
    image: PackedImage,
    channels: usize,
    gray_2d: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = (image.width as usize, image.height as usize);
    if channels == 4 && cfg!(target_endian = "little") {
        let words = image.pixels.into_pyarray(py).reshape([h, w])?;
        return words
            .call_method1("view", ("uint8",))?
            .call_method1("reshape", ((h, w, 4),));
    }
    let values = keep(
        image.pixels.iter().map(|p| p.to_le_bytes()),
        channels,
        w * h,
    )?;
    shaped(values.into_pyarray(py).into_any(), h, w, channels, gray_2d)
}

/// The numpy array of a 16-bit or float result at `depth` with `channels` (float64 widened
/// from the engine's f32).
pub(crate) fn float_out<'py>(
    py: Python<'py>,
    image: FloatImage,
    depth: Depth,
    channels: usize,
    gray_2d: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = (image.width as usize, image.height as usize);
    let flat = if depth == Depth::U16 {
        let values = keep(
            image
                .pixels
                .iter()
                .map(|t| t.map(|v| (v * 65535.0).round().clamp(0.0, 65535.0) as u16)),
            channels,
            w * h,
        )?;
        values.into_pyarray(py).into_any()
    } else if depth == Depth::F64 {
        keep(
            image.pixels.iter().map(|t| t.map(f64::from)),
            channels,
            w * h,
        )?
        .into_pyarray(py)
        .into_any()
    } else {
        keep(image.pixels.into_iter(), channels, w * h)?
            .into_pyarray(py)
            .into_any()
    };
    shaped(flat, h, w, channels, gray_2d)
}

fn shaped<'py>(
    flat: Bound<'py, PyAny>,
    h: usize,
    w: usize,
    channels: usize,
    gray_2d: bool,
) -> PyResult<Bound<'py, PyAny>> {
    if channels == 1 && gray_2d {
        flat.call_method1("reshape", ((h, w),))
    } else {
        flat.call_method1("reshape", ((h, w, channels),))
    }
}

/// Whether `value` (already inspected as one channel) is (H, W) rather than (H, W, 1).
pub(crate) fn is_2d(value: &Bound<'_, PyAny>) -> bool {
    value.cast::<PyUntypedArray>().is_ok_and(|a| a.ndim() == 2)
}
