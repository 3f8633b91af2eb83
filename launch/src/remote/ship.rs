//! Files that travel with an operator to the machine that runs it
//! ([`hitl_sdk::Operator::SHIPPED_FILES`]: a policy's model). The GCS reads each where the flow
//! file is and puts it in the start request; the agent writes it into the run's own directory
//! and points the param there, so the drone needs no copy and a restarted operator finds it
//! again.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use base64::{engine::general_purpose::STANDARD, Engine};

use super::protocol::{RemoteOperator, ShippedFile};
use hitl_sdk::BuiltinKind;

/// The largest file that travels (an ONNX policy is kilobytes to a few megabytes; a start
/// request is one Zenoh query).
pub const MAX_SHIPPED_BYTES: usize = 64 << 20;

/// On the GCS: the files `kind`'s params name, read relative to `base` (the flow file's
/// directory), by param name.
pub fn pack(
    operator: &str,
    kind: &BuiltinKind,
    params: &serde_json::Value,
    base: &Path,
) -> Result<BTreeMap<String, ShippedFile>, String> {
    let mut files = BTreeMap::new();
    for param in kind.shipped_files {
        let Some(value) = params.get(*param).and_then(|v| v.as_str()) else {
            continue;
        };
        let path = base.join(value);
        let bytes = std::fs::read(&path).map_err(|e| {
            format!(
                "operator '{operator}': cannot read its {param} {} to send it along: {e}",
                path.display()
            )
        })?;
        if bytes.len() > MAX_SHIPPED_BYTES {
            return Err(format!(
                "operator '{operator}': its {param} {} is {} MiB, more than the {} MiB that \
                 travel with an operator; copy it to the agent's machine and name it with an \
                 absolute path, or load it with `hitl-flow policy load` once the flow runs",
                path.display(),
                bytes.len() >> 20,
                MAX_SHIPPED_BYTES >> 20
            ));
        }
        let name = path
            .file_name()
            .map_or_else(|| "file".to_owned(), |n| n.to_string_lossy().into_owned());
        files.insert(
            (*param).to_owned(),
            ShippedFile {
                name,
                base64: STANDARD.encode(&bytes),
            },
        );
    }
    Ok(files)
}

/// On the agent: writes `op`'s shipped files into `dir` and returns its params pointing there.
pub fn unpack(op: &RemoteOperator, dir: &Path) -> Result<serde_json::Value, String> {
    let mut params = op.wiring.params.clone();
    for (param, file) in &op.files {
        // Refused before decoding: the request comes from the network, whatever `pack` allows.
        if file.base64.len() > MAX_SHIPPED_BYTES.div_ceil(3) * 4 {
            return Err(format!(
                "operator '{}': its {param} is larger than the {} MiB that travel with an operator",
                op.id,
                MAX_SHIPPED_BYTES >> 20
            ));
        }
        let bytes = STANDARD
            .decode(&file.base64)
            .map_err(|e| format!("operator '{}': its {param} arrived damaged ({e})", op.id))?;
        let path = shipped_path(dir, &op.id, param, &file.name);
        let written = std::fs::create_dir_all(dir).and_then(|()| std::fs::write(&path, &bytes));
        written.map_err(|e| {
            format!(
                "operator '{}': cannot keep its {param} at {}: {e}",
                op.id,
                path.display()
            )
        })?;
        match params.as_object_mut() {
            Some(object) => {
                object.insert(param.clone(), path.display().to_string().into());
            }
            None => {
                return Err(format!(
                    "operator '{}': a {param} was sent, but its params are not a mapping",
                    op.id
                ))
            }
        }
    }
    Ok(params)
}

/// `dir/<operator>-<param>-<name>`, kept to its last component: every part of it comes from
/// the network, and none may lead out of `dir`.
fn shipped_path(dir: &Path, operator: &str, param: &str, name: &str) -> PathBuf {
    let name = Path::new(name)
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    let file = format!("{operator}-{param}-{name}");
    let file = Path::new(&file)
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    dir.join(file)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    #[test]
    fn a_name_from_the_network_stays_in_the_directory() {
        let dir = Path::new("/var/lib/run");
        for name in ["../../etc/passwd", "/etc/passwd", "model.onnx"] {
            let path = shipped_path(dir, "policy", "model", name);
            assert_eq!(path.parent().unwrap(), dir, "{name}");
        }
        for (operator, param) in [("../../etc/x", "model"), ("policy", "a/../../b")] {
            let path = shipped_path(dir, operator, param, "m.onnx");
            assert_eq!(path.parent().unwrap(), dir, "{operator} {param}");
        }
        assert_eq!(
            shipped_path(dir, "policy", "model", ".."),
            dir.join("policy-model-file")
        );
    }
}

#[cfg(test)]
mod hostile {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use std::collections::BTreeMap;

    use super::*;
    use hitl_sdk::wiring::Wiring;

    use crate::remote::protocol::RemoteExec;

    fn sent(base64: String) -> RemoteOperator {
        RemoteOperator {
            id: "policy".into(),
            exec: RemoteExec::Builtin("policy".into()),
            env: BTreeMap::new(),
            wiring: Wiring {
                flow: "f".into(),
                operator: "policy".into(),
                inputs: BTreeMap::new(),
                outputs: BTreeMap::new(),
                params: serde_json::json!({ "model": "m.onnx" }),
                zenoh: serde_json::json!({}),
            },
            restart: crate::spec::Restart::default().into(),
            critical: false,
            realtime: false,
            files: BTreeMap::from([(
                "model".into(),
                ShippedFile {
                    name: "m.onnx".into(),
                    base64,
                },
            )]),
        }
    }

    #[test]
    fn an_oversized_or_damaged_file_is_refused_and_nothing_is_written() {
        let dir = std::env::temp_dir().join(format!("hitl-ship-{}", std::process::id()));
        let huge = "A".repeat(MAX_SHIPPED_BYTES.div_ceil(3) * 4 + 4);
        let error = unpack(&sent(huge), &dir).unwrap_err();
        assert!(error.contains("larger than"), "{error}");
        let error = unpack(&sent("not base64!".into()), &dir).unwrap_err();
        assert!(error.contains("arrived damaged"), "{error}");
        assert!(!dir.exists());
        let params = unpack(&sent(STANDARD.encode(b"onnx")), &dir).unwrap();
        let path = PathBuf::from(params["model"].as_str().unwrap());
        assert_eq!(std::fs::read(&path).unwrap(), b"onnx");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
