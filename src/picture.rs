// SPDX-License-Identifier: MIT OR Apache-2.0
//! Pictures in memory, as every path reads and writes them: packed RGBA8 (one u32 a pixel, R in
//! the low byte, what the GPU's `unpack4x8unorm` reads), RGBA f32 for 16-bit and float pictures
//! (what an rgba32float texture holds), and [`Picture`], a picture at its own depth. Files are
//! in [`crate::io::picture`]; the filters that sample these are in [`crate::cpu::sampling`] (the
//! spec) and [`crate::fast`] (the production CPU path).

/// A packed RGBA8 picture, one u32 per pixel (R in the low byte), row-major, as the GPU reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct PackedImage {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Pixels.
    pub pixels: Vec<u32>,
}

/// A packed RGBA8 picture borrowed from elsewhere (a [`PackedImage`], a numpy array of the Python
/// package): the same layout, no copy. Every 8-bit sampler takes one (`impl Into<PackedRef>`, so
/// `&PackedImage` works as it is).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PackedRef<'a> {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Pixels, row-major, `width * height` of them.
    pub pixels: &'a [u32],
}

/// The largest difference of one channel between two packed RGBA8 pixels, in 8-bit steps.
#[must_use]
pub fn lsb_difference(a: u32, b: u32) -> u8 {
    a.to_le_bytes()
        .into_iter()
        .zip(b.to_le_bytes())
        .map(|(x, y)| x.abs_diff(y))
        .max()
        .unwrap_or(0)
}

impl<'a> From<&'a PackedImage> for PackedRef<'a> {
    fn from(image: &'a PackedImage) -> PackedRef<'a> {
        PackedRef {
            width: image.width,
            height: image.height,
            pixels: &image.pixels,
        }
    }
}

impl<'a> PackedRef<'a> {
    /// `pixels` as a `width` x `height` picture, or `None` where their count is not the
    /// product.
    #[must_use]
    pub fn new(width: u32, height: u32, pixels: &'a [u32]) -> Option<PackedRef<'a>> {
        (pixels.len() as u64 == u64::from(width) * u64::from(height)).then_some(PackedRef {
            width,
            height,
            pixels,
        })
    }

    /// An owned copy.
    #[must_use]
    pub fn to_owned_image(&self) -> PackedImage {
        PackedImage {
            width: self.width,
            height: self.height,
            pixels: self.pixels.to_vec(),
        }
    }
}

impl PackedImage {
    /// Packs an RGBA8 image.
    #[must_use]
    pub fn from_rgba(image: &image::RgbaImage) -> PackedImage {
        PackedImage {
            width: image.width(),
            height: image.height(),
            pixels: image.pixels().map(|p| u32::from_le_bytes(p.0)).collect(),
        }
    }

    /// Unpacks into an RGBA8 image.
    #[must_use]
    pub fn to_rgba(&self) -> image::RgbaImage {
        let bytes = self.rgba_bytes().into_owned();
        image::RgbaImage::from_raw(self.width, self.height, bytes).unwrap_or_default()
    }

    /// The largest difference of one channel between two pictures of one size, in 8-bit steps
    /// (255 where the sizes differ).
    #[must_use]
    pub fn max_lsb_difference(&self, other: &PackedImage) -> u8 {
        if (self.width, self.height) != (other.width, other.height) {
            return u8::MAX;
        }
        self.pixels
            .iter()
            .zip(&other.pixels)
            .map(|(&a, &b)| lsb_difference(a, b))
            .max()
            .unwrap_or(0)
    }

    /// PSNR in dB over R, G and B of the pixels both pictures draw (alpha not 0), peak 255:
    /// 10·log10(255² / MSE), +∞ where they agree there or share no such pixel; 0 where the
    /// sizes differ. (`crate::compare` computes the rendering tests' figures on any picture,
    /// with a mask; this is the quick check of two renders of one view, whose undrawn pixels
    /// are transparent.)
    #[must_use]
    pub fn psnr_where_both_drawn(&self, other: &PackedImage) -> f64 {
        if (self.width, self.height) != (other.width, other.height) {
            return 0.0;
        }
        let (mut sum, mut n) = (0.0, 0usize);
        for (p, q) in self.pixels.iter().zip(&other.pixels) {
            let (p, q) = (p.to_le_bytes(), q.to_le_bytes());
            if p[3] == 0 || q[3] == 0 {
                continue;
            }
            for k in 0..3 {
                let d = f64::from(p[k]) - f64::from(q[k]);
                sum += d * d;
                n += 1;
            }
        }
        10.0 * (255.0f64 * 255.0 / (sum / n.max(1) as f64)).log10()
    }

    /// The pixels as interleaved R, G, B, A bytes: borrowed on little-endian machines, where
    /// the packing is already that byte order, copied elsewhere.
    #[must_use]
    pub fn rgba_bytes(&self) -> std::borrow::Cow<'_, [u8]> {
        if cfg!(target_endian = "little") {
            std::borrow::Cow::Borrowed(bytemuck::cast_slice(&self.pixels))
        } else {
            std::borrow::Cow::Owned(self.pixels.iter().flat_map(|p| p.to_le_bytes()).collect())
        }
    }
}

/// A picture of 16-bit or float pixels, as RGBA f32 (16-bit values scaled to [0, 1]); the GPU
/// reads it from an rgba32float texture.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatImage {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Pixels, row-major.
    pub pixels: Vec<[f32; 4]>,
    /// Whether the values are confined to [0, 1] (16-bit pictures) rather than float data.
    pub unit_range: bool,
}

/// The channels a picture file holds: grey (one channel, two with alpha) or colour, with or
/// without alpha. Pictures are sampled as RGBA whatever they hold; a batch writes each output
/// with the channels its input had ([`Channels::of_output`]), so that a grey camera's frames stay
/// grey (a quarter of the bytes as RGBA) and a picture without alpha gets none it does not need.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channels {
    /// One colour channel (R = G = B in the RGBA the picture is sampled as).
    pub grey: bool,
    /// An alpha channel.
    pub alpha: bool,
}

impl Channels {
    /// Colour and alpha: what every picture is sampled as, and written as where nothing else is
    /// asked.
    pub const RGBA: Channels = Channels {
        grey: false,
        alpha: true,
    };

    /// The channels of a picture sampled from one with `self`'s channels over `background` (the
    /// colour where a ray has no source): grey where the input is grey and the background too
    /// (a grey input's samples keep R = G = B: every filter treats the channels alike), alpha
    /// where the input has it or the background is not opaque.
    #[must_use]
    pub fn of_output(self, background: [f32; 4]) -> Channels {
        let [r, g, b, a] = background;
        Channels {
            grey: self.grey && r == g && g == b,
            alpha: self.alpha || a < 1.0,
        }
    }

    /// "grey", "grey and alpha", "RGB" or "RGBA".
    #[must_use]
    pub fn name(self) -> &'static str {
        match (self.grey, self.alpha) {
            (true, false) => "grey",
            (true, true) => "grey and alpha",
            (false, false) => "RGB",
            (false, true) => "RGBA",
        }
    }
}

/// A picture at its depth.
#[derive(Clone, Debug, PartialEq)]
pub enum Picture {
    /// 8 bits per channel.
    Rgba8(PackedImage),
    /// 16 bits per channel, as [0, 1] floats (`unit_range`).
    Rgba16(FloatImage),
    /// Float channels.
    Float(FloatImage),
}

impl Picture {
    /// Width and height.
    #[must_use]
    pub fn size(&self) -> (u32, u32) {
        match self {
            Picture::Rgba8(p) => (p.width, p.height),
            Picture::Rgba16(f) | Picture::Float(f) => (f.width, f.height),
        }
    }

    /// The picture at 8 bits a channel, to draw on or preview: 16-bit and float samples
    /// clamped to [0, 1] and rounded to the nearest of 255 steps (an HDR frame's highlights
    /// clip).
    #[must_use]
    pub fn to_rgba8(&self) -> image::RgbaImage {
        match self {
            Picture::Rgba8(p) => p.to_rgba(),
            Picture::Rgba16(f) | Picture::Float(f) => {
                let bytes = f
                    .pixels
                    .iter()
                    .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
                    .collect();
                image::RgbaImage::from_raw(f.width, f.height, bytes).unwrap_or_default()
            }
        }
    }

    /// "8-bit", "16-bit" or "float".
    #[must_use]
    pub fn depth_name(&self) -> &'static str {
        match self {
            Picture::Rgba8(_) => "8-bit",
            Picture::Rgba16(_) => "16-bit",
            Picture::Float(_) => "float",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::PackedImage;

    fn picture(pixels: Vec<u32>) -> PackedImage {
        PackedImage {
            width: pixels.len() as u32,
            height: 1,
            pixels,
        }
    }

    #[test]
    fn psnr_counts_only_the_pixels_both_pictures_draw() {
        // Pixel 0: R differs by 3 and B by 4 (MSE over its 3 values: 25/3); pixel 1 is
        // transparent in one picture and differs wildly; pixel 2 is the same.
        let a = picture(vec![0xff00_0000 | 10, 0xffff_ffff, 0xff12_3456]);
        let b = picture(vec![0xff04_0000 | 13, 0x0000_0000, 0xff12_3456]);
        let mse = 25.0 / 6.0;
        let expected = 10.0 * (255.0f64 * 255.0 / mse).log10();
        assert!((a.psnr_where_both_drawn(&b) - expected).abs() < 1e-12);
        assert_eq!(a.psnr_where_both_drawn(&b), b.psnr_where_both_drawn(&a));
        assert_eq!(a.psnr_where_both_drawn(&a), f64::INFINITY);
        let shorter = picture(vec![0xff00_0000; 2]);
        assert_eq!(a.psnr_where_both_drawn(&shorter), 0.0);
    }
}
