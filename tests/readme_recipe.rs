// SPDX-License-Identifier: MIT OR Apache-2.0
//! The README's CI recipe for rendering tests, run as written: its `render` and `compare` lines
//! through a shell with the built binary on PATH, against an expected picture made on the CPU
//! path (so the recipe's render, on the GPU where there is one, is compared across devices). Its
//! install line is not run here (it needs root and the network; `.ci/run` does it): it must name
//! the packages `.ci/run` installs.

use std::path::Path;
use std::process::Command;

fn recipe() -> Vec<String> {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let start = readme
        .find("<!-- ci-recipe -->")
        .expect("the README's CI recipe");
    let end = readme
        .find("<!-- /ci-recipe -->")
        .expect("the recipe's end marker");
    readme[start..end]
        .lines()
        .filter(|l| !l.starts_with("<!--") && !l.starts_with("```") && !l.trim().is_empty())
        .map(str::to_owned)
        .collect()
}

#[test]
fn the_readme_ci_recipe_runs_as_written() {
    let lines = recipe();
    assert_eq!(lines.len(), 3, "a three-line recipe: {lines:?}");
    let ci =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(".ci/run")).unwrap();
    for package in ["mesa-vulkan-drivers", "libvulkan1"] {
        assert!(
            lines[0].contains(package) && ci.contains(package),
            "{package}"
        );
    }
    let binary = Path::new(env!("CARGO_BIN_EXE_visphere"));
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("tests")).unwrap();
    std::fs::write(
        d.join("tests/view.toml"),
        "model = \"universal\"\nk = 0.0\nwidth = 480\nheight = 480\nfov_deg = 220.0\nyaw_deg = 15.0\n",
    )
    .unwrap();
    let expected = Command::new(binary)
        .current_dir(d)
        .env("XDG_RUNTIME_DIR", d)
        .args([
            "--device",
            "cpu",
            "render",
            "--view",
            "tests/view.toml",
            "--scene",
            "markers",
        ])
        .args(["-o", "tests/expected.png"])
        .output()
        .unwrap();
    assert!(expected.status.success(), "{expected:?}");
    let path = format!(
        "{}:{}",
        binary.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for line in &lines[1..] {
        let run = Command::new("bash")
            .args(["-c", line])
            .current_dir(d)
            .env("PATH", &path)
            .env("XDG_RUNTIME_DIR", d)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "`{line}` failed:\n{}\n{}",
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
    }
    assert!(d.join("actual.png").exists() && d.join("diff.png").exists());
}
