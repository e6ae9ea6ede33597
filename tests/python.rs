// SPDX-License-Identifier: MIT OR Apache-2.0
//! The Python package, tested from `cargo test --release` (the README's one test command):
//!
//! * [`pytest_suite_passes`]: a virtual environment under `target/python-test/dev` (made once,
//!   remade when `python/requirements-test.txt` changes) gets the package installed from
//!   `python/` (`pip install --no-build-isolation ./python`: maturin builds the native module in
//!   this workspace's `target/`), then `pytest python/tests` runs with `VISPHERE_BIN` pointing at
//!   the binary these tests built, so every function is compared with the command line.
//! * [`stubs_match_the_native_module`]: in the same environment, mypy's `stubtest` compares
//!   `python/visphere/_visphere.pyi` with the built module (every class, function, parameter and
//!   default; a stub that lags behind the module, as the detector's `search` once did, fails).
//! * [`readme_examples_type_check`]: `mypy` on the README's Python examples in that
//!   environment, against the package's stubs and OpenCV's.
//! * [`readme_example_runs_in_a_fresh_environment`]: a new virtual environment in a temporary
//!   folder, `pip install ./python opencv-python-headless` exactly as the README says, then every
//!   README block marked `<!-- python-example -->` runs as written, from the repository root.
//!
//! Where Python 3.9+ with `venv` is missing, or pip cannot reach a package index, these tests
//! skip with a notice, unless `VISPHERE_REQUIRE_PYTHON=1` (`.ci/run` sets it), where they fail;
//! with it, a pytest case that skips fails the run too.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Held while a test builds the package: the two tests' builds share `target/` and maturin
/// writes the same wheel file name into `target/wheels/`, so two at once can read each other's
/// half-written wheel.
static BUILDING: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// `pip install ARGS` of the package into `venv`, one build at a time.
fn install_package(venv: &Venv, args: &[&str]) -> Option<()> {
    let _one_at_a_time = BUILDING
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    venv.pip_install(args)
}

fn required() -> bool {
    std::env::var("VISPHERE_REQUIRE_PYTHON").is_ok_and(|v| v == "1")
}

/// Skips (returns `None`) or, under `VISPHERE_REQUIRE_PYTHON=1`, fails with `reason`.
fn unavailable<T>(reason: &str) -> Option<T> {
    assert!(
        !required(),
        "VISPHERE_REQUIRE_PYTHON=1 but the Python tests cannot run: {reason}"
    );
    eprintln!(
        "skipping the Python tests: {reason} (VISPHERE_REQUIRE_PYTHON=1 makes this a failure)"
    );
    None
}

/// The interpreter that makes the environments: `VISPHERE_PYTHON`, else `python3`, if it is 3.9
/// or newer.
fn interpreter() -> Option<PathBuf> {
    let python =
        std::env::var_os("VISPHERE_PYTHON").map_or_else(|| "python3".into(), PathBuf::from);
    let version = Command::new(&python)
        .args(["-c", "import sys, venv; print(sys.version_info >= (3, 9))"])
        .output();
    match version {
        Ok(out) if String::from_utf8_lossy(&out.stdout).trim() == "True" => Some(python),
        Ok(out) => unavailable(&format!(
            "{} is older than 3.9 or has no venv module: {}",
            python.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )),
        Err(e) => unavailable(&format!("{}: {e}", python.display())),
    }
}

/// A virtual environment: its folder.
struct Venv {
    dir: PathBuf,
}

impl Venv {
    /// Makes a virtual environment at `dir` with `python`.
    fn create(python: &Path, dir: &Path) -> Option<Venv> {
        let out = run(Command::new(python)
            .args(["-m", "venv", "--clear"])
            .arg(dir));
        if !out.status.success() {
            return unavailable(&format!("`python3 -m venv` failed: {}", text(&out)));
        }
        Some(Venv {
            dir: dir.to_path_buf(),
        })
    }

    fn bin(&self, name: &str) -> PathBuf {
        self.dir.join("bin").join(name)
    }

    /// A command run as if the environment were activated (maturin finds itself on PATH).
    fn command(&self, program: &str) -> Command {
        let mut command = Command::new(self.bin(program));
        let path = std::env::var_os("PATH").unwrap_or_default();
        let mut paths = vec![self.dir.join("bin")];
        paths.extend(std::env::split_paths(&path));
        command
            .env("PATH", std::env::join_paths(paths).expect("PATH"))
            .env("VIRTUAL_ENV", &self.dir)
            .env_remove("PYTHONHOME")
            .current_dir(ROOT);
        command
    }

    /// `pip install ARGS`, or why it failed (a network problem skips, anything else fails).
    fn pip_install(&self, args: &[&str]) -> Option<()> {
        let out = run(self
            .command("python")
            .args(["-m", "pip", "install", "--disable-pip-version-check", "-q"])
            .args(args));
        if out.status.success() {
            return Some(());
        }
        let message = text(&out);
        let offline = [
            "No matching distribution",
            "Could not find a version",
            "Network is unreachable",
            "Temporary failure in name resolution",
            "Max retries exceeded",
        ]
        .iter()
        .any(|sign| message.contains(sign));
        if offline {
            return unavailable(&format!("pip cannot reach a package index: {message}"));
        }
        panic!("pip install {} failed:\n{message}", args.join(" "));
    }
}

fn run(command: &mut Command) -> Output {
    command
        .output()
        .unwrap_or_else(|e| panic!("running {command:?}: {e}"))
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The development environment under `target/`, made and the package installed into it once
/// for this test binary ([`make_dev_environment`]): the tests that use it run in parallel, and
/// none may reinstall the package while another imports it.
fn dev_environment(python: &Path) -> Option<&'static Venv> {
    static DEV: std::sync::OnceLock<Option<Venv>> = std::sync::OnceLock::new();
    DEV.get_or_init(|| make_dev_environment(python)).as_ref()
}

/// The development environment under `target/`, its requirements installed (again only when
/// they change), and the package built from `python/` into it.
fn make_dev_environment(python: &Path) -> Option<Venv> {
    let dir = Path::new(ROOT).join("target/python-test/dev");
    let requirements = Path::new(ROOT).join("python/requirements-test.txt");
    let wanted = std::fs::read_to_string(&requirements).expect("python/requirements-test.txt");
    let stamp = dir.join("visphere-requirements.txt");
    let venv = if std::fs::read_to_string(&stamp).ok().as_deref() == Some(wanted.as_str())
        && dir.join("bin/python").exists()
    {
        Venv { dir }
    } else {
        let venv = Venv::create(python, &dir)?;
        venv.pip_install(&["-r", requirements.to_str().expect("path")])?;
        std::fs::write(&stamp, &wanted).expect("stamp");
        venv
    };
    install_package(
        &venv,
        &[
            "--no-build-isolation",
            "--no-deps",
            "--force-reinstall",
            "./python",
        ],
    )?;
    Some(venv)
}

#[test]
fn pytest_suite_passes() {
    let Some(venv) = interpreter().and_then(|python| dev_environment(&python)) else {
        return;
    };
    let scratch = tempfile::tempdir().expect("temp dir");
    let out = run(venv
        .command("python")
        .args([
            "-m",
            "pytest",
            "-q",
            "-rs",
            "-p",
            "no:cacheprovider",
            "python/tests",
        ])
        .env("VISPHERE_BIN", env!("CARGO_BIN_EXE_visphere"))
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var_os("XDG_RUNTIME_DIR").unwrap_or_else(|| scratch.path().into()),
        )
        .env("TMPDIR", scratch.path()));
    let report = text(&out);
    println!("{report}");
    assert!(out.status.success(), "pytest failed:\n{report}");
    let summary = report
        .lines()
        .rev()
        .find(|l| l.contains(" passed"))
        .unwrap_or("");
    assert!(
        !(required() && summary.contains("skipped")),
        "VISPHERE_REQUIRE_PYTHON=1 but pytest skipped cases: {summary}"
    );
}

#[test]
fn stubs_match_the_native_module() {
    let Some(venv) = interpreter().and_then(|python| dev_environment(&python)) else {
        return;
    };
    // From a folder without `python/visphere/` in it, so that the installed package (the built
    // module beside its stubs) is what is compared, not the source folder.
    let scratch = tempfile::tempdir().expect("temp dir");
    let out = run(venv
        .command("python")
        .args(["-m", "mypy.stubtest", "visphere"])
        .current_dir(scratch.path())
        .env("MYPY_CACHE_DIR", scratch.path().join("mypy-cache")));
    let report = text(&out);
    assert!(out.status.success(), "stubtest:\n{report}");
}

/// The README's Python examples type-check: `mypy` on each, in the same environment, against
/// the installed package's stubs and OpenCV's own (a stub that types a documented call wrongly,
/// or an example that passes `cv2.imread`'s possible `None` on, fails).
#[test]
fn readme_examples_type_check() {
    let examples = readme_examples();
    assert!(examples.len() >= 2, "the README has its Python examples");
    let Some(venv) = interpreter().and_then(|python| dev_environment(&python)) else {
        return;
    };
    let scratch = tempfile::tempdir().expect("temp dir");
    let files: Vec<String> = examples
        .iter()
        .enumerate()
        .map(|(i, example)| {
            let name = format!("readme_example_{i}.py");
            std::fs::write(scratch.path().join(&name), &example.code).expect("example file");
            name
        })
        .collect();
    let out = run(venv
        .command("python")
        .args(["-m", "mypy", "--no-error-summary"])
        .args(&files)
        .current_dir(scratch.path())
        .env("MYPY_CACHE_DIR", scratch.path().join("mypy-cache")));
    let report = text(&out);
    assert!(
        out.status.success(),
        "mypy on the README's examples:\n{report}"
    );
}

/// A README example: its code, and the output the README shows for it (the ```text block right
/// after it, if any).
struct Example {
    code: String,
    output: Option<String>,
}

/// The README's Python blocks marked `<!-- python-example -->`, in order.
fn readme_examples() -> Vec<Example> {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).expect("README.md");
    let mut examples = Vec::new();
    let mut rest = readme.as_str();
    while let Some(at) = rest.find("<!-- python-example -->") {
        rest = &rest[at..];
        let start = rest
            .find("```python\n")
            .expect("a python block after the marker")
            + 10;
        let end = rest[start..].find("```").expect("the block's end") + start;
        let code = rest[start..end].to_string();
        rest = &rest[end + 3..];
        let output = rest
            .trim_start()
            .strip_prefix("```text\n")
            .and_then(|block| block.find("```").map(|e| block[..e].to_string()));
        examples.push(Example { code, output });
    }
    examples
}

/// Whether `printed` is the README's `shown` output: the same words, and numbers within 0.02 of
/// the README's (OpenCV's detector, installed at its newest version as the README says, may move
/// a corner by a hair between releases).
fn same_output(printed: &str, shown: &str) -> bool {
    let tokens = |text: &str| -> Vec<String> {
        text.split(|c: char| c.is_whitespace() || "[](),=".contains(c))
            .filter(|t| !t.is_empty())
            .map(str::to_string)
            .collect()
    };
    let (a, b) = (tokens(printed), tokens(shown));
    a.len() == b.len()
        && a.iter()
            .zip(&b)
            .all(|(x, y)| match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(u), Ok(v)) => (u - v).abs() <= 0.02,
                _ => x == y,
            })
}

#[test]
fn readme_example_runs_in_a_fresh_environment() {
    let examples = readme_examples();
    assert!(examples.len() >= 2, "the README has its Python examples");
    let Some(python) = interpreter() else { return };
    let fresh = tempfile::tempdir().expect("temp dir");
    let Some(venv) = Venv::create(&python, &fresh.path().join("venv")) else {
        return;
    };
    // As the README says: the package from source, and OpenCV for the example.
    if install_package(&venv, &["./python", "opencv-python-headless"]).is_none() {
        return;
    }
    for (i, example) in examples.iter().enumerate() {
        let script = fresh.path().join(format!("example_{i}.py"));
        std::fs::write(&script, &example.code).expect("script");
        let out = run(venv
            .command("python")
            .arg(&script)
            .env("XDG_RUNTIME_DIR", fresh.path()));
        assert!(
            out.status.success(),
            "README Python example {i} failed:\n{}\n{}",
            example.code,
            text(&out)
        );
        if let Some(shown) = &example.output {
            let printed = String::from_utf8_lossy(&out.stdout);
            assert!(
                same_output(&printed, shown),
                "README Python example {i} prints something else than the README shows:\n{printed}\nagainst\n{shown}"
            );
        }
        println!("example {i}:\n{}", text(&out));
    }
}
