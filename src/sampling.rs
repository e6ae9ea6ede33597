// SPDX-License-Identifier: MIT OR Apache-2.0
//! Interpolation filters and backgrounds shared by the GPU kernels that sample pictures and
//! their CPU twins (`shaders/shared/sampling.wgsl`, `src/cpu/sampling.rs`).

use std::str::FromStr;

/// How a picture is sampled between pixel centres. All are computed in floating point (no
/// quantised coordinates).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u32)]
pub enum Filter {
    /// The nearest pixel.
    Nearest = 0,
    /// Bilinear, 2 x 2 taps.
    #[default]
    Bilinear = 1,
    /// Bicubic Catmull-Rom, 4 x 4 taps.
    Bicubic = 2,
    /// Lanczos-3, 6 x 6 taps, normalised.
    Lanczos3 = 3,
}

impl Filter {
    /// Every filter, in the order of their WGSL `filter_kind` values.
    pub const ALL: [Filter; 4] = [
        Filter::Nearest,
        Filter::Bilinear,
        Filter::Bicubic,
        Filter::Lanczos3,
    ];
}

impl FromStr for Filter {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "nearest" => Ok(Filter::Nearest),
            "bilinear" => Ok(Filter::Bilinear),
            "bicubic" => Ok(Filter::Bicubic),
            "lanczos" | "lanczos3" => Ok(Filter::Lanczos3),
            other => Err(format!(
                "unknown interpolation `{other}` (nearest, bilinear, bicubic, lanczos3)"
            )),
        }
    }
}

/// What pixels with no source get: RGBA in [0, 1]; transparent by default.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Background(pub [f32; 4]);

impl FromStr for Background {
    type Err = String;
    /// "transparent", "black", "white", or "#rrggbb" / "#rrggbbaa".
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "transparent" => return Ok(Background([0.0; 4])),
            "black" => return Ok(Background([0.0, 0.0, 0.0, 1.0])),
            "white" => return Ok(Background([1.0; 4])),
            _ => {}
        }
        let hex = s.strip_prefix('#').ok_or_else(|| {
            format!("unknown background `{s}` (transparent, black, white or #rrggbb[aa])")
        })?;
        if !(hex.len() == 6 || hex.len() == 8) || !hex.chars().all(|c| c.is_ascii_hexdigit()) {
            return Err(format!("background `{s}` is not #rrggbb or #rrggbbaa"));
        }
        let channel = |i: usize| {
            u8::from_str_radix(&hex[2 * i..2 * i + 2], 16)
                .map(|v| f32::from(v) / 255.0)
                .unwrap_or(0.0)
        };
        Ok(Background([
            channel(0),
            channel(1),
            channel(2),
            if hex.len() == 8 { channel(3) } else { 1.0 },
        ]))
    }
}
