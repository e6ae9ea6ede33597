// SPDX-License-Identifier: MIT OR Apache-2.0
//! Marker dictionaries: OpenCV's predefined ArUco dictionaries (their bit tables in
//! `src/markers/tables/`, written from OpenCV by `make_aruco_tables.py` there, Apache-2.0) and the
//! AprilTag families 36h11, 25h9 and 16h5 (their codes from kornia-apriltag, which carries the
//! AprilTag project's tables).
//!
//! # Cells
//!
//! A marker of an N-cell dictionary is a square of (N + 2) x (N + 2) cells: a one-cell black
//! border around N x N data cells, 1 = white. [`Dictionary::cells`] gives them row-major from the
//! top-left as the marker is printed (OpenCV's `generateImageMarker`, the AprilTag project's
//! tag images); its corners A, B, C, D are the border's outer corners top-left, top-right,
//! bottom-right, bottom-left: the order `visphere pose` takes ([`crate::pose`]).
//!
//! # As a kornia family
//!
//! kornia's decoder (the AprilTag library's) turns a code by a quarter turn with a shift of its
//! bits, so a family's bits must be listed in four quarters, each the previous turned 90°
//! clockwise, the centre cell of an odd grid last. `Dictionary::kornia_family` lists an ArUco
//! dictionary's cells in that order: quarter 0 is the block of rows 0..⌊N/2⌋ and columns
//! 0..⌈N/2⌉, and cell (x, y) turns to (N − 1 − y, x). The AprilTag families already are.

use std::sync::{Arc, OnceLock};

use kornia_apriltag::family::{TagFamily, TagFamilyKind};

/// The ArUco bit tables: (cells per side, table text).
const ARUCO_4X4: &str = include_str!("tables/aruco_4x4.txt");
const ARUCO_5X5: &str = include_str!("tables/aruco_5x5.txt");
const ARUCO_6X6: &str = include_str!("tables/aruco_6x6.txt");
const ARUCO_7X7: &str = include_str!("tables/aruco_7x7.txt");
const ARUCO_ORIGINAL: &str = include_str!("tables/aruco_original.txt");

/// Which family of markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Dictionary {
    /// An OpenCV ArUco dictionary: N x N data cells, its first `count` markers.
    Aruco {
        /// Data cells per side, 4 to 7.
        cells: u8,
        /// Markers in the dictionary: 50, 100, 250 or 1000.
        count: u16,
    },
    /// OpenCV's `DICT_ARUCO_ORIGINAL` (5 x 5, 1024 markers).
    ArucoOriginal,
    /// An AprilTag family.
    AprilTag(AprilTagFamily),
}

/// The AprilTag families visphere detects.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AprilTagFamily {
    /// tag36h11: 6 x 6 cells, 587 codes.
    Tag36h11,
    /// tag25h9: 5 x 5 cells, 35 codes.
    Tag25h9,
    /// tag16h5: 4 x 4 cells, 30 codes.
    Tag16h5,
}

/// A name that is not a dictionary.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown marker family `{0}` (aruco:4x4_50 ... aruco:7x7_1000, aruco:original, apriltag:36h11, apriltag:25h9, apriltag:16h5, or OpenCV's names of them: DICT_4X4_50, DICT_ARUCO_ORIGINAL, DICT_APRILTAG_36H11, ...)"
)]
pub struct UnknownDictionary(pub String);

impl std::str::FromStr for Dictionary {
    type Err = UnknownDictionary;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let unknown = || UnknownDictionary(text.to_string());
        let mut lower = text.trim().to_ascii_lowercase();
        // OpenCV's names, as `cv2.aruco` spells them: DICT_4X4_50, DICT_ARUCO_ORIGINAL,
        // DICT_APRILTAG_36H11 (its other AprilTag and ArUco-MIP families are not held here).
        if let Some(opencv) = lower.strip_prefix("dict_") {
            lower = match opencv.strip_prefix("apriltag_") {
                Some(family) => format!("apriltag:{family}"),
                None if opencv == "aruco_original" => "aruco:original".to_string(),
                None => format!("aruco:{opencv}"),
            };
        }
        let (kind, name) = lower.split_once(':').ok_or_else(unknown)?;
        match kind {
            "aruco" if name == "original" => Ok(Dictionary::ArucoOriginal),
            "aruco" => {
                let (size, count) = name.split_once('_').ok_or_else(unknown)?;
                let cells = match size {
                    "4x4" => 4,
                    "5x5" => 5,
                    "6x6" => 6,
                    "7x7" => 7,
                    _ => return Err(unknown()),
                };
                let count = match count {
                    "50" => 50,
                    "100" => 100,
                    "250" => 250,
                    "1000" => 1000,
                    _ => return Err(unknown()),
                };
                Ok(Dictionary::Aruco { cells, count })
            }
            "apriltag" => match name.trim_start_matches("tag") {
                "36h11" => Ok(Dictionary::AprilTag(AprilTagFamily::Tag36h11)),
                "25h9" => Ok(Dictionary::AprilTag(AprilTagFamily::Tag25h9)),
                "16h5" => Ok(Dictionary::AprilTag(AprilTagFamily::Tag16h5)),
                _ => Err(unknown()),
            },
            _ => Err(unknown()),
        }
    }
}

impl std::fmt::Display for Dictionary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Dictionary::Aruco { cells, count } => write!(f, "aruco:{cells}x{cells}_{count}"),
            Dictionary::ArucoOriginal => write!(f, "aruco:original"),
            Dictionary::AprilTag(AprilTagFamily::Tag36h11) => write!(f, "apriltag:36h11"),
            Dictionary::AprilTag(AprilTagFamily::Tag25h9) => write!(f, "apriltag:25h9"),
            Dictionary::AprilTag(AprilTagFamily::Tag16h5) => write!(f, "apriltag:16h5"),
        }
    }
}

/// A parsed ArUco table: its codes in id order.
fn aruco_table(text: &str) -> Vec<u64> {
    text.lines()
        .filter(|line| !line.starts_with('#') && !line.trim().is_empty())
        .map(|line| u64::from_str_radix(line.trim(), 16).expect("the built-in tables are hex"))
        .collect()
}

/// The codes of a table, parsed once.
fn table(which: &'static str, cell: &'static OnceLock<Vec<u64>>) -> &'static [u64] {
    cell.get_or_init(|| aruco_table(which))
}

static TABLE_4X4: OnceLock<Vec<u64>> = OnceLock::new();
static TABLE_5X5: OnceLock<Vec<u64>> = OnceLock::new();
static TABLE_6X6: OnceLock<Vec<u64>> = OnceLock::new();
static TABLE_7X7: OnceLock<Vec<u64>> = OnceLock::new();
static TABLE_ORIGINAL: OnceLock<Vec<u64>> = OnceLock::new();

/// Row-major position (x, y) of each bit of a kornia family's code, most significant first, in
/// the quarter-turn order of the module docs, for an N x N grid.
fn quartered_layout(n: usize) -> Vec<(usize, usize)> {
    let (rows, cols) = (n / 2, n.div_ceil(2));
    let quarter: Vec<(usize, usize)> = (0..rows)
        .flat_map(|y| (0..cols).map(move |x| (x, y)))
        .collect();
    let mut layout = Vec::with_capacity(n * n);
    let mut current = quarter;
    for _ in 0..4 {
        layout.extend_from_slice(&current);
        current = current.iter().map(|&(x, y)| (n - 1 - y, x)).collect();
    }
    if n % 2 == 1 {
        layout.push((n / 2, n / 2));
    }
    layout
}

impl Dictionary {
    /// Every dictionary visphere knows, for listings and tests.
    #[must_use]
    pub fn all() -> Vec<Dictionary> {
        let mut all = Vec::new();
        for cells in 4..=7 {
            for count in [50, 100, 250, 1000] {
                all.push(Dictionary::Aruco { cells, count });
            }
        }
        all.push(Dictionary::ArucoOriginal);
        for family in [
            AprilTagFamily::Tag36h11,
            AprilTagFamily::Tag25h9,
            AprilTagFamily::Tag16h5,
        ] {
            all.push(Dictionary::AprilTag(family));
        }
        all
    }

    /// Data cells per side (N; the marker is N + 2 cells across with its border).
    #[must_use]
    pub fn data_cells(self) -> usize {
        match self {
            Dictionary::Aruco { cells, .. } => usize::from(cells),
            Dictionary::ArucoOriginal => 5,
            Dictionary::AprilTag(AprilTagFamily::Tag36h11) => 6,
            Dictionary::AprilTag(AprilTagFamily::Tag25h9) => 5,
            Dictionary::AprilTag(AprilTagFamily::Tag16h5) => 4,
        }
    }

    /// Cells across the marker with its black border (N + 2).
    #[must_use]
    pub fn cells_across(self) -> usize {
        self.data_cells() + 2
    }

    /// Markers in the dictionary (ids 0 .. len).
    #[must_use]
    pub fn len(self) -> usize {
        self.codes().len()
    }

    /// Whether the dictionary has no markers (never, for the built-in ones).
    #[must_use]
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// Bits a detection may have wrong and still decode: OpenCV's `maxCorrectionBits` for the
    /// ArUco dictionaries, at most 2 (kornia's decoder takes up to 3; 2 keeps false detections on
    /// textured pictures out); for AprilTag 2 (36h11, min. distance 11), 1 (25h9), 0 (16h5,
    /// min. distance 5, which otherwise decodes noise).
    #[must_use]
    pub fn corrected_bits(self) -> u8 {
        let opencv: u8 = match self {
            Dictionary::Aruco { cells: 4, count } => u8::from(count < 1000),
            Dictionary::Aruco { cells: 5, count } => 3 - u8::from(count >= 250),
            Dictionary::Aruco { cells: 6, count } => match count {
                50 => 6,
                100 | 250 => 5,
                _ => 4,
            },
            Dictionary::Aruco { count, .. } => match count {
                50 => 9,
                100 | 250 => 8,
                _ => 6,
            },
            Dictionary::ArucoOriginal => 1,
            Dictionary::AprilTag(AprilTagFamily::Tag36h11) => 2,
            Dictionary::AprilTag(AprilTagFamily::Tag25h9) => 1,
            Dictionary::AprilTag(AprilTagFamily::Tag16h5) => 0,
        };
        opencv.min(2)
    }

    /// The codes in id order, the module docs' row-major cells for ArUco; kornia's bit order for
    /// AprilTag (see [`Dictionary::cells`] for cells of either).
    fn codes(self) -> &'static [u64] {
        match self {
            Dictionary::Aruco { cells, count } => {
                let full = match cells {
                    4 => table(ARUCO_4X4, &TABLE_4X4),
                    5 => table(ARUCO_5X5, &TABLE_5X5),
                    6 => table(ARUCO_6X6, &TABLE_6X6),
                    _ => table(ARUCO_7X7, &TABLE_7X7),
                };
                &full[..usize::from(count).min(full.len())]
            }
            Dictionary::ArucoOriginal => table(ARUCO_ORIGINAL, &TABLE_ORIGINAL),
            Dictionary::AprilTag(family) => &april_family(family).1,
        }
    }

    /// The N x N data cells of marker `id`, row-major from the top-left, `true` = white; `None`
    /// when the dictionary has no such id.
    #[must_use]
    pub fn cells(self, id: usize) -> Option<Vec<bool>> {
        let code = *self.codes().get(id)?;
        let n = self.data_cells();
        let mut cells = vec![false; n * n];
        match self {
            Dictionary::AprilTag(family) => {
                let tag = &april_family(family).0;
                for (i, (&x, &y)) in tag.bit_x.iter().zip(&tag.bit_y).enumerate() {
                    let bit = (code >> (tag.nbits - 1 - i)) & 1 == 1;
                    cells[(y as usize - 1) * n + (x as usize - 1)] = bit;
                }
            }
            _ => {
                for (i, cell) in cells.iter_mut().enumerate() {
                    *cell = (code >> (n * n - 1 - i)) & 1 == 1;
                }
            }
        }
        Some(cells)
    }

    /// The dictionary as a kornia-apriltag family (module docs), built once per dictionary.
    pub(crate) fn kornia_family(
        self,
    ) -> Result<TagFamilyKind, kornia_apriltag::errors::AprilTagError> {
        static BUILT: OnceLock<std::sync::Mutex<Vec<(Dictionary, TagFamilyKind)>>> =
            OnceLock::new();
        let built = BUILT.get_or_init(Default::default);
        let mut built = built
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some((_, kind)) = built.iter().find(|(d, _)| *d == self) {
            return Ok(kind.clone());
        }
        let kind = match self {
            Dictionary::AprilTag(family) => {
                let mut tag = april_family(family).0.clone();
                tag.set_max_hamming(self.corrected_bits())?;
                TagFamilyKind::Custom(Arc::new(tag))
            }
            _ => TagFamilyKind::Custom(Arc::new(self.aruco_family()?)),
        };
        built.push((self, kind.clone()));
        Ok(kind)
    }

    /// An ArUco dictionary in kornia's form: its codes re-listed in the quarter-turn order.
    fn aruco_family(self) -> Result<TagFamily, kornia_apriltag::errors::AprilTagError> {
        let n = self.data_cells();
        let layout = quartered_layout(n);
        let codes: Vec<usize> = (0..self.len())
            .map(|id| {
                let cells = self.cells(id).expect("ids below len");
                layout.iter().fold(0usize, |code, &(x, y)| {
                    (code << 1) | usize::from(cells[y * n + x])
                })
            })
            .collect();
        let corrected = self.corrected_bits();
        let border = n + 2;
        let quick_decode = kornia_apriltag::decoder::QuickDecode::new(n * n, &codes, corrected)?;
        let to_i8 = |v: usize| i8::try_from(v + 1).expect("at most 7 cells");
        Ok(TagFamily {
            name: self.to_string(),
            width_at_border: border,
            reversed_border: false,
            total_width: border + 2,
            nbits: n * n,
            bit_x: layout.iter().map(|&(x, _)| to_i8(x)).collect(),
            bit_y: layout.iter().map(|&(_, y)| to_i8(y)).collect(),
            code_data: codes,
            min_hamming: 2 * corrected + 1,
            quick_decode,
            sharpening_buffer: kornia_apriltag::decoder::SharpeningBuffer::new(
                (border + 2) * (border + 2),
            ),
        })
    }
}

/// An AprilTag family's kornia definition and its codes as u64, built once.
fn april_family(family: AprilTagFamily) -> &'static (TagFamily, Vec<u64>) {
    static FAMILIES: [OnceLock<(TagFamily, Vec<u64>)>; 3] =
        [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    let (index, build): (usize, fn() -> Result<TagFamily, _>) = match family {
        AprilTagFamily::Tag36h11 => (0, TagFamily::tag36_h11),
        AprilTagFamily::Tag25h9 => (1, TagFamily::tag25_h9),
        AprilTagFamily::Tag16h5 => (2, TagFamily::tag16_h5),
    };
    FAMILIES[index].get_or_init(|| {
        let tag = build().expect("kornia's built-in families build");
        let codes: Vec<u64> = tag.code_data.iter().map(|&c| c as u64).collect();
        (tag, codes)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_tables_have_their_sizes() {
        for dictionary in Dictionary::all() {
            let name = dictionary.to_string();
            assert_eq!(name.parse::<Dictionary>().unwrap(), dictionary);
            let expected = match dictionary {
                Dictionary::Aruco { count, .. } => usize::from(count),
                Dictionary::ArucoOriginal => 1024,
                Dictionary::AprilTag(AprilTagFamily::Tag36h11) => 587,
                Dictionary::AprilTag(AprilTagFamily::Tag25h9) => 35,
                Dictionary::AprilTag(AprilTagFamily::Tag16h5) => 30,
            };
            assert_eq!(dictionary.len(), expected, "{name}");
            let n = dictionary.data_cells();
            assert_eq!(dictionary.cells(0).unwrap().len(), n * n);
            assert!(dictionary.cells(expected).is_none());
        }
        assert!("aruco:8x8_50".parse::<Dictionary>().is_err());
        assert!("tag36h11".parse::<Dictionary>().is_err());
        // OpenCV's names (`cv2.aruco.DICT_4X4_50`'s), any case; its families not held here
        // are refused.
        for (opencv, ours) in [
            ("DICT_4X4_50", "aruco:4x4_50"),
            ("DICT_7X7_1000", "aruco:7x7_1000"),
            ("DICT_ARUCO_ORIGINAL", "aruco:original"),
            ("DICT_APRILTAG_36H11", "apriltag:36h11"),
            ("dict_apriltag_16h5", "apriltag:16h5"),
        ] {
            assert_eq!(
                opencv.parse::<Dictionary>(),
                ours.parse::<Dictionary>(),
                "{opencv}"
            );
        }
        for refused in [
            "DICT_APRILTAG_36H10",
            "DICT_ARUCO_MIP_36H12",
            "DICT_8X8_50",
            "DICT_",
        ] {
            assert!(refused.parse::<Dictionary>().is_err(), "{refused}");
        }
    }

    #[test]
    fn quartered_layout_covers_the_grid_once_and_turns_by_quarters() {
        for n in 4..=7 {
            let layout = quartered_layout(n);
            assert_eq!(layout.len(), n * n);
            let mut seen = vec![false; n * n];
            for &(x, y) in &layout {
                assert!(!seen[y * n + x], "n {n}: ({x}, {y}) twice");
                seen[y * n + x] = true;
            }
            let quarter = n * n / 4;
            for i in 0..3 * quarter {
                let (x, y) = layout[i];
                assert_eq!(layout[i + quarter], (n - 1 - y, x));
            }
        }
        // The AprilTag families list their bits the same way.
        let tag = &april_family(AprilTagFamily::Tag36h11).0;
        let layout: Vec<(usize, usize)> = tag
            .bit_x
            .iter()
            .zip(&tag.bit_y)
            .map(|(&x, &y)| (x as usize - 1, y as usize - 1))
            .collect();
        for i in 0..27 {
            let (x, y) = layout[i];
            assert_eq!(layout[i + 9], (5 - y, x));
        }
    }

    #[test]
    fn aruco_cells_are_opencvs() {
        // DICT_4X4_50 id 0 and DICT_6X6_250 id 23, read from cv2.aruco's generateImageMarker.
        let cells = |d: &str, id| {
            d.parse::<Dictionary>()
                .unwrap()
                .cells(id)
                .unwrap()
                .iter()
                .map(|&c| u8::from(c))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            cells("aruco:4x4_50", 0),
            [1, 0, 1, 1, 0, 1, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0]
        );
        assert_eq!(
            cells("aruco:4x4_1000", 1),
            [0, 0, 0, 0, 1, 1, 1, 1, 1, 0, 0, 1, 1, 0, 1, 0]
        );
    }
}
