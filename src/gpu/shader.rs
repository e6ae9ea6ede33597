// SPDX-License-Identifier: MIT OR Apache-2.0
//! WGSL sources and the one composition step that joins them.
//!
//! Every kernel lives in `shaders/<name>.wgsl`, shared code in `shaders/shared/<module>.wgsl`.
//! Both are embedded in the binary. A kernel pulls in shared code with a directive alone on its
//! line:
//!
//! ```text
//! #import universal_lens
//! ```
//!
//! which is replaced by the text of `shaders/shared/universal_lens.wgsl` (itself composed, so
//! shared modules may import each other). Each module is included once per kernel, at its first
//! import; later imports of it are dropped. An unknown module, or any other line starting with
//! `#`, is an error naming the file and line. Nothing else in the source is touched.

use crate::error::{Error, Result};

/// One embedded WGSL file.
#[derive(Clone, Copy, Debug)]
pub struct ShaderFile {
    /// Kernel or module name: the file's stem.
    pub name: &'static str,
    /// Path relative to the crate root, for messages.
    pub path: &'static str,
    /// Pipeline label, `visphere.<name>`.
    pub label: &'static str,
    /// The file's text.
    pub source: &'static str,
}

macro_rules! shader_files {
    ($dir:literal: $($name:literal),* $(,)?) => {
        &[$(ShaderFile {
            name: $name,
            path: concat!("shaders/", $dir, $name, ".wgsl"),
            label: concat!("visphere.", $name),
            source: include_str!(concat!("../../shaders/", $dir, $name, ".wgsl")),
        }),*]
    };
}

/// Shared modules, `shaders/shared/*.wgsl`.
pub const SHARED_MODULES: &[ShaderFile] = shader_files!("shared/":
    "brown_conrady", "double_sphere_lens", "eucm_lens", "fov_lens", "kb4_lens", "lens",
    "lens_types", "mei_lens", "opencv_lens", "precise_math", "sampling", "ucm_lens",
    "universal_lens", "vector_map_lens",
);

/// Compute kernels, `shaders/*.wgsl`; each has a CPU twin of the same name in `src/cpu/`.
pub const KERNELS: &[ShaderFile] =
    shader_files!("": "bake", "lens_map", "pose", "remap", "reproject", "scene", "warp");

/// The kernel named `name`.
pub fn kernel(name: &str) -> Result<&'static ShaderFile> {
    KERNELS
        .iter()
        .find(|k| k.name == name)
        .ok_or_else(|| Error::Shader(format!("no WGSL kernel named `{name}`")))
}

/// Resolves the `#import` directives of `file` (see the module documentation).
pub fn compose(file: &ShaderFile) -> Result<String> {
    let mut included = Vec::new();
    let mut out = String::with_capacity(file.source.len() * 2);
    compose_into(file, &mut included, &mut out)?;
    Ok(out)
}

fn compose_into(
    file: &ShaderFile,
    included: &mut Vec<&'static str>,
    out: &mut String,
) -> Result<()> {
    for (index, line) in file.source.lines().enumerate() {
        let trimmed = line.trim();
        if !trimmed.starts_with('#') {
            out.push_str(line);
            out.push('\n');
            continue;
        }
        let at = || format!("{}:{}", file.path, index + 1);
        let module_name = trimmed
            .strip_prefix("#import")
            .map(str::trim)
            .filter(|name| !name.is_empty() && !name.contains(char::is_whitespace))
            .ok_or_else(|| Error::Shader(format!("{}: unknown directive `{trimmed}`", at())))?;
        let module = SHARED_MODULES
            .iter()
            .find(|m| m.name == module_name)
            .ok_or_else(|| {
                let known: Vec<_> = SHARED_MODULES.iter().map(|m| m.name).collect();
                Error::Shader(format!(
                    "{}: unknown module `{module_name}` (known: {})",
                    at(),
                    known.join(", ")
                ))
            })?;
        if included.contains(&module.name) {
            continue;
        }
        included.push(module.name);
        out.push_str(&format!("// ---- begin {} ----\n", module.path));
        compose_into(module, included, out)?;
        out.push_str(&format!("// ---- end {} ----\n", module.path));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imports_once_and_rejects_unknown_modules() {
        let kernel = ShaderFile {
            name: "t",
            path: "shaders/t.wgsl",
            label: "visphere.t",
            source: "#import universal_lens\n#import universal_lens\nfn f() {}\n",
        };
        let composed = compose(&kernel).unwrap();
        assert_eq!(composed.matches("struct UniversalLens").count(), 1);
        let bad = ShaderFile {
            name: "t",
            path: "shaders/t.wgsl",
            label: "visphere.t",
            source: "fn f() {}\n#import nope\n",
        };
        let message = compose(&bad).unwrap_err().to_string();
        assert!(
            message.contains("shaders/t.wgsl:2") && message.contains("`nope`"),
            "{message}"
        );
    }
}
