// SPDX-License-Identifier: MIT OR Apache-2.0
//! The kept fuzz corpora (`fuzz/kept-corpus/`) through the real command line. The fuzz targets
//! call the library's readers; this runs the built binary on the same inputs, each as the file a
//! user would pass, through the command that reads it, and checks what a user sees: an exit
//! code of the command's own (0, 1, or 3 for a batch with a failed item), never a panic or an
//! abort; an error of exit 1 on one line; no control character of the input echoed raw onto the
//! terminal (a TOML key holding ESC or a form feed had been; `visphere::display::printable`);
//! every run over in 30 s.
//!
//! A sample is taken: every 16th input of each corpus, by name (about 1,800 runs, 11 s on this
//! project's 2-core machine). `VISPHERE_CORPORA_EVERY=1` runs them all (about 28,000, 3 minutes).
//!
//! Keep in sync: a fuzz target whose inputs a command reads gets a row in [`CASES`].

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// The lens and view the commands are given beside each input: a 7 x 5 fisheye (the fuzz targets'
/// small vector maps are its map) and a 16 x 12 rectilinear view.
const LENS: &str = "model = \"universal\"\nk = 0.0\nfov_deg = 200.0\nwidth = 7\nheight = 5\n";
const VIEW: &str = "k = 1.0\nwidth = 16\nheight = 12\nfov_deg = 90.0\n";
/// A view facing marker `m` of `poses.json` (the `poses` corpus's files are put there).
const FACING_VIEW: &str = "k = 1.0\nwidth = 16\nheight = 12\nfov_deg = 90.0\n\
                           face_marker = { poses = \"poses.json\", id = \"m\" }\n";
/// The pose file beside a view file input (what the `view_file` target puts beside its inputs).
const POSES: &str = r#"{"quads": [{"id": "m", "status": "ok", "rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation": [0,0,1]}]}"#;

/// One corpus through one command.
struct Case {
    /// The corpus: `fuzz/kept-corpus/<corpus>`.
    corpus: &'static str,
    /// The name the input is written as; with several, the input's first byte picks one (index
    /// modulo their count) and the rest is the file, as the target reads it.
    names: &'static [&'static str],
    /// The command, `INPUT` for the input's name.
    args: &'static [&'static str],
    /// Whether exit code 3 (a batch with a failed item) is the command's own.
    batch: bool,
}

const CASES: &[Case] = &[
    Case {
        corpus: "lens_file",
        names: &["input.toml"],
        args: &["lens", "info", "INPUT"],
        batch: false,
    },
    Case {
        corpus: "detection_views",
        names: &["input.toml"],
        args: &["lens", "info", "INPUT"],
        batch: false,
    },
    Case {
        corpus: "detection_lens",
        names: &["input.toml"],
        args: &["lens", "info", "INPUT"],
        batch: false,
    },
    Case {
        corpus: "view_file",
        names: &["input.toml"],
        args: &[
            "bake",
            "--lens",
            "lens.toml",
            "--view",
            "INPUT",
            "-o",
            "out.npy",
        ],
        batch: false,
    },
    Case {
        corpus: "poses",
        names: &["poses.json"],
        args: &[
            "bake",
            "--lens",
            "lens.toml",
            "--view",
            "facing.toml",
            "-o",
            "out.npy",
        ],
        batch: false,
    },
    Case {
        corpus: "corners",
        names: &["input.json"],
        args: &[
            "pose",
            "--lens",
            "lens.toml",
            "--corners",
            "INPUT",
            "--marker-size",
            "0.1",
            "-o",
            "out.json",
        ],
        batch: true,
    },
    Case {
        corpus: "calibration",
        names: &["input.yaml"],
        args: &["lens", "import", "INPUT", "-o", "out.toml"],
        batch: false,
    },
    Case {
        corpus: "marker_file",
        names: &["input.toml"],
        args: &[
            "render",
            "--view",
            "view.toml",
            "--markers",
            "INPUT",
            "-o",
            "out.png",
        ],
        batch: false,
    },
    Case {
        corpus: "picture",
        names: &["input.jpg", "input.png", "input.tif", "input.exr"],
        args: &["compare", "INPUT", "INPUT"],
        batch: false,
    },
    Case {
        corpus: "vector_map",
        names: &["input.exr", "input.png"],
        args: &["lens", "info", "INPUT"],
        batch: false,
    },
];

/// Whether a terminal would act on `c` (what `printable` escapes).
fn acts_on_a_terminal(c: char) -> bool {
    (c.is_control() && c != '\n')
        || matches!(
            c,
            '\u{2028}' | '\u{2029}' | '\u{200e}' | '\u{200f}' | '\u{61c}'
        )
        || ('\u{202a}'..='\u{202e}').contains(&c)
        || ('\u{2066}'..='\u{2069}').contains(&c)
}

/// Runs `args` in `dir` with its stderr captured; `None` if it ran past `limit` (then killed).
fn run_within(dir: &Path, args: &[String], limit: Duration) -> Option<(Option<i32>, String)> {
    let child = Command::new(env!("CARGO_BIN_EXE_visphere"))
        .current_dir(dir)
        .arg("--device")
        .arg("cpu")
        .args(args)
        .env("XDG_RUNTIME_DIR", dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run visphere");
    let output = common::cli::wait_with_deadline(child, limit)?;
    Some((
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    ))
}

/// What is wrong with a run's `code` and `stderr`, if anything.
fn fault(case: &Case, code: Option<i32>, stderr: &str) -> Option<String> {
    let own = matches!(code, Some(0 | 1)) || (case.batch && code == Some(3));
    if !own {
        return Some(format!("exit {code:?}"));
    }
    if stderr.contains("panicked") {
        return Some("a panic".into());
    }
    if code == Some(1) && stderr.lines().count() != 1 {
        return Some(format!("{} lines for one error", stderr.lines().count()));
    }
    if let Some(c) = stderr.chars().find(|&c| acts_on_a_terminal(c)) {
        return Some(format!("{c:?} printed raw"));
    }
    None
}

/// The `picture` corpus as one folder of pictures (each input named by its first byte, as the
/// target reads it), in `dir/pictures`; their names.
fn picture_folder(dir: &Path) -> Vec<String> {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/kept-corpus/picture");
    let folder = dir.join("pictures");
    std::fs::create_dir(&folder).unwrap();
    let mut names = Vec::new();
    let mut inputs: Vec<PathBuf> = std::fs::read_dir(corpus)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .collect();
    inputs.sort();
    for (index, input) in inputs.iter().enumerate() {
        let bytes = std::fs::read(input).unwrap();
        let Some((kind, rest)) = bytes.split_first() else {
            continue;
        };
        let extension = ["jpg", "png", "tif", "exr"][usize::from(*kind) % 4];
        let name = format!("p{index:04}.{extension}");
        std::fs::write(folder.join(&name), rest).unwrap();
        names.push(name);
    }
    names
}

/// The whole `picture` corpus as one batch, through `rectify` and `detect`: the batch goes on
/// past every bad picture to the end, names each picture in its report (written or failed, and
/// why), exits 3 where any failed, and ends within two minutes (both took under a second here).
#[test]
fn a_batch_of_the_picture_corpus_reports_every_picture() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::cli::write(d, "lens.toml", LENS);
    common::cli::write(d, "view.toml", VIEW);
    let names = picture_folder(d);
    assert!(names.len() > 1000, "{} pictures", names.len());
    let commands: [&[&str]; 2] = [
        &[
            "rectify",
            "--lens",
            "lens.toml",
            "--view",
            "view.toml",
            "pictures",
            "--output-dir",
            "out",
        ],
        &[
            "detect",
            "--lens",
            "lens.toml",
            "--markers",
            "aruco:4x4_50",
            "pictures",
            "-o",
            "corners",
        ],
    ];
    for command in commands {
        let args: Vec<String> = command.iter().map(|a| a.to_string()).collect();
        let (code, stderr) = run_within(d, &args, Duration::from_secs(120))
            .unwrap_or_else(|| panic!("visphere {command:?} still running after 120 s"));
        assert_eq!(code, Some(3), "visphere {command:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        if let Some(c) = stderr.chars().find(|&c| acts_on_a_terminal(c)) {
            panic!("visphere {command:?} printed {c:?} raw");
        }
        let unreported: Vec<_> = names
            .iter()
            .filter(|name| {
                // A failure names the input; a picture rectify wrote, its output.
                let stem = name.split('.').next().unwrap();
                !stderr.contains(&format!("pictures/{name}"))
                    && !stderr.contains(&format!("wrote out/{stem}."))
            })
            .collect();
        assert!(
            unreported.is_empty(),
            "visphere {command:?} did not report {} pictures, {:?} among them",
            unreported.len(),
            unreported.first()
        );
    }
}

#[test]
fn the_kept_fuzz_corpora_through_the_command_line() {
    let every: usize = std::env::var("VISPHERE_CORPORA_EVERY")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|&n| n > 0)
        .unwrap_or(16);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/kept-corpus");
    // The fuzz targets' small vector maps, beside every input (a lens file's `path = "map.exr"`).
    let maps = tempfile::tempdir().unwrap();
    common::cli::write(maps.path(), "lens.toml", LENS);
    for map in ["map.exr", "map.png"] {
        common::cli::visphere(
            maps.path(),
            &["--device", "cpu", "bake", "--lens", "lens.toml", "-o", map],
        )
        .success();
    }
    let mut faults = Vec::new();
    let mut runs = 0;
    for case in CASES {
        let mut inputs: Vec<PathBuf> = std::fs::read_dir(root.join(case.corpus))
            .unwrap_or_else(|e| panic!("fuzz/kept-corpus/{}: {e}", case.corpus))
            .map(|entry| entry.unwrap().path())
            .collect();
        inputs.sort();
        assert!(
            inputs.len() > 100,
            "fuzz/kept-corpus/{}: {} inputs",
            case.corpus,
            inputs.len()
        );
        for input in inputs.iter().step_by(every) {
            let bytes = std::fs::read(input).unwrap();
            let (name, bytes) = match case.names {
                [only] => (*only, &bytes[..]),
                names => match bytes.split_first() {
                    Some((kind, rest)) => (names[usize::from(*kind) % names.len()], rest),
                    None => continue,
                },
            };
            let dir = tempfile::tempdir().unwrap();
            let d = dir.path();
            for (file, text) in [
                ("lens.toml", LENS),
                ("view.toml", VIEW),
                ("facing.toml", FACING_VIEW),
                ("poses.json", POSES),
            ] {
                common::cli::write(d, file, text);
            }
            for map in ["map.exr", "map.png"] {
                std::fs::copy(maps.path().join(map), d.join(map)).unwrap();
            }
            std::fs::write(d.join(name), bytes).unwrap();
            let args: Vec<String> = case
                .args
                .iter()
                .map(|a| {
                    if *a == "INPUT" {
                        name.to_string()
                    } else {
                        a.to_string()
                    }
                })
                .collect();
            runs += 1;
            let what = format!(
                "{} {}: visphere {}",
                case.corpus,
                input.display(),
                args.join(" ")
            );
            match run_within(d, &args, Duration::from_secs(30)) {
                None => faults.push(format!("{what}: still running after 30 s")),
                Some((code, stderr)) => {
                    if let Some(fault) = fault(case, code, &stderr) {
                        faults.push(format!("{what}: {fault}: {stderr:?}"));
                    }
                }
            }
        }
    }
    assert!(
        faults.is_empty(),
        "{} of {runs} runs:\n{}",
        faults.len(),
        faults.join("\n")
    );
}
