// SPDX-License-Identifier: MIT OR Apache-2.0
//! Every WGSL file under shaders/ is registered, composes, and passes naga's parser and
//! validator, without a GPU; and every kernel has its four faces: the WGSL file, its host code
//! (`src/gpu/<name>.rs`), its CPU twin (`src/cpu/<name>.rs`) and a `<name>_matches_cpu` test in
//! `tests/gpu_vs_cpu.rs`.

use std::path::Path;

use visphere::gpu::shader::{KERNELS, SHARED_MODULES, ShaderFile, compose};

fn validate(file: &ShaderFile) {
    let source = compose(file).unwrap_or_else(|e| panic!("{}: {e}", file.path));
    let module = naga::front::wgsl::parse_str(&source).unwrap_or_else(|e| {
        panic!(
            "{} does not parse:\n{}",
            file.path,
            e.emit_to_string(&source)
        )
    });
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .unwrap_or_else(|e| {
        panic!(
            "{} does not validate:\n{}",
            file.path,
            e.emit_to_string(&source)
        )
    });
}

#[test]
fn every_shader_composes_and_validates() {
    for file in SHARED_MODULES.iter().chain(KERNELS) {
        validate(file);
    }
}

#[test]
fn every_wgsl_file_on_disk_is_registered_with_its_text() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut on_disk = Vec::new();
    for dir in ["shaders", "shaders/shared"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "wgsl") {
                on_disk.push(
                    path.strip_prefix(root)
                        .unwrap()
                        .to_string_lossy()
                        .into_owned(),
                );
            }
        }
    }
    on_disk.sort();
    let mut registered: Vec<String> = SHARED_MODULES
        .iter()
        .chain(KERNELS)
        .map(|f| f.path.to_string())
        .collect();
    registered.sort();
    assert_eq!(on_disk, registered);
    for file in SHARED_MODULES.iter().chain(KERNELS) {
        assert_eq!(
            std::fs::read_to_string(root.join(file.path)).unwrap(),
            file.source,
            "{}",
            file.path
        );
    }
}

#[test]
fn every_kernel_has_a_cpu_twin_of_the_same_name() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for kernel in KERNELS {
        for side in ["cpu", "gpu"] {
            let twin = root
                .join("src")
                .join(side)
                .join(format!("{}.rs", kernel.name));
            assert!(twin.exists(), "{} has no {}", kernel.path, twin.display());
        }
    }
}

#[test]
fn every_kernel_has_a_gpu_vs_cpu_test() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tests = std::fs::read_to_string(root.join("tests/gpu_vs_cpu.rs")).unwrap();
    for kernel in KERNELS {
        let test = format!("fn {}_matches_cpu()", kernel.name);
        assert!(
            tests.contains(&format!("#[test]\n{test}")),
            "{} has no `{test}` test in tests/gpu_vs_cpu.rs",
            kernel.path
        );
    }
}
