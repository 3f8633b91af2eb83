//! Finding and loading ONNX Runtime. The library is the one in the `onnxruntime` wheel that
//! `scripts/setup` installs into `.venv`, found without configuration; `ORT_DYLIB_PATH` overrides
//! it. When it is missing, the error says where it looked and what to run.

use std::{
    path::{Path, PathBuf},
    sync::OnceLock,
};

use ort::environment::Environment;

#[derive(Debug, Clone, thiserror::Error)]
pub enum RuntimeError {
    #[error(
        "ONNX Runtime not found (looked for libonnxruntime.so in {looked}). Run scripts/setup, \
         which installs the onnxruntime wheel into .venv, or set ORT_DYLIB_PATH to a \
         libonnxruntime.so"
    )]
    NotFound { looked: String },
    #[error("cannot load ONNX Runtime from {path}: {reason}. Reinstall it with scripts/setup or point ORT_DYLIB_PATH at a working libonnxruntime.so")]
    Load { path: PathBuf, reason: String },
}

/// The process-wide ONNX Runtime environment, loaded on first use.
pub fn environment() -> Result<&'static Environment, RuntimeError> {
    static ENVIRONMENT: OnceLock<Result<Environment, RuntimeError>> = OnceLock::new();
    ENVIRONMENT
        .get_or_init(|| {
            let path = locate()?;
            let load = |reason: String| RuntimeError::Load {
                path: path.clone(),
                reason,
            };
            let builder = ort::init_from(&path).map_err(|e| load(e.to_string()))?;
            let environment = builder
                .with_name("hitl-flow")
                .build()
                .map_err(|e| load(e.to_string()))?;
            tracing::debug!("ONNX Runtime from {}", path.display());
            Ok(environment)
        })
        .as_ref()
        .map_err(Clone::clone)
}

/// Where libonnxruntime.so is: `ORT_DYLIB_PATH`, the active virtualenv, or a `.venv` in the
/// current directory, the executable's directory, or any directory above them — and last the
/// `.venv` of the source checkout this binary was built from, so a binary built elsewhere
/// (a shared `CARGO_TARGET_DIR`, `cargo install --path cli`) still finds what `scripts/setup`
/// installed, whatever directory a flow runs in.
pub fn locate() -> Result<PathBuf, RuntimeError> {
    if let Some(path) = std::env::var_os("ORT_DYLIB_PATH") {
        return Ok(PathBuf::from(path));
    }
    let mut venvs: Vec<PathBuf> = Vec::new();
    if let Some(venv) = std::env::var_os("VIRTUAL_ENV") {
        venvs.push(PathBuf::from(venv));
    }
    let starts = [
        std::env::current_dir().ok(),
        std::env::current_exe()
            .ok()
            .and_then(|e| e.parent().map(Path::to_path_buf)),
    ];
    for start in starts.into_iter().flatten() {
        venvs.extend(start.ancestors().map(|dir| dir.join(".venv")));
    }
    venvs.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv"));
    for venv in &venvs {
        if let Some(found) = in_venv(venv) {
            return Ok(found);
        }
    }
    let mut looked: Vec<String> = venvs
        .iter()
        .filter(|v| v.exists())
        .map(|v| v.display().to_string())
        .collect();
    looked.insert(0, "ORT_DYLIB_PATH (unset)".into());
    looked.push(
        "every .venv above the current and the executable's directory, and in the checkout it was built from"
            .into(),
    );
    Err(RuntimeError::NotFound {
        looked: looked.join(", "),
    })
}

/// `<venv>/lib/python3.*/site-packages/onnxruntime/capi/libonnxruntime.so*`.
fn in_venv(venv: &Path) -> Option<PathBuf> {
    let lib = std::fs::read_dir(venv.join("lib")).ok()?;
    let mut found: Vec<PathBuf> = lib
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("python3"))
        .filter_map(|e| std::fs::read_dir(e.path().join("site-packages/onnxruntime/capi")).ok())
        .flat_map(|dir| dir.flatten().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("libonnxruntime.so"))
        })
        .collect();
    // The fully versioned name (libonnxruntime.so.1.31.1) is the real file.
    found.sort_by_key(|p| std::cmp::Reverse(p.as_os_str().len()));
    found.into_iter().next()
}
