//! What travels with the data: the run directory's name, and the flow itself — the dataflow
//! YAML, every operator's params and every ONNX model the params name — as MCAP metadata and
//! attachments of every file. The launcher names the flow file in `HITL_DATAFLOW`.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
    sync::Arc,
};

use hitl_sdk::wiring::{DATAFLOW_ENV_VAR, FLOW_OVERRIDES_ENV_VAR, FLOW_PARAMS_ENV_VAR};

use crate::writer::{Extras, ONNX_MEDIA_TYPE};

/// `2026-12-15T01-29-56Z-sim-goto-tag`: sortable, readable, no `:` (awkward in file names).
pub fn run_name(now_ns: u64, flow: &str) -> String {
    let secs = now_ns / 1_000_000_000;
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (year, month, day) = civil_from_days(days);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}-{:02}-{:02}Z-{flow}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Days since 1970-01-01 → (year, month, day), proleptic Gregorian (H. Hinnant's algorithm).
fn civil_from_days(days: u64) -> (u64, u64, u64) {
    let z = days + 719_468;
    let era = z / 146_097;
    let doe = z % 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + u64::from(month <= 2);
    (year, month, day)
}

/// A directory for this run under `root`, created; `-2`, `-3`... if the name is taken.
pub fn create_run_dir(root: &Path, name: &str) -> std::io::Result<(PathBuf, String)> {
    std::fs::create_dir_all(root)?;
    let mut candidate = name.to_owned();
    for n in 2u32.. {
        match std::fs::create_dir(root.join(&candidate)) {
            Ok(()) => {
                // The run's directory must outlive a power cut like the files in it.
                crate::durable::sync_dir(root)?;
                return Ok((root.join(&candidate), candidate));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                candidate = format!("{name}-{n}");
            }
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("no free run directory name"))
}

/// The flow's file, params and models, read once at start. What cannot be read is named in
/// the returned warnings and left out; the recording goes on without it.
pub fn collect(flow: &str, run: &str, recorder: &str) -> (Extras, Vec<String>) {
    let mut warnings = Vec::new();
    let mut extras = Extras::default();
    let mut about = BTreeMap::from([
        ("flow".to_owned(), flow.to_owned()),
        ("run".to_owned(), run.to_owned()),
        ("recorder".to_owned(), recorder.to_owned()),
    ]);
    let Some(path) = std::env::var_os(DATAFLOW_ENV_VAR).map(PathBuf::from) else {
        warnings.push(format!(
            "{DATAFLOW_ENV_VAR} is not set (not started by `hitl-flow up`?): the dataflow is not recorded"
        ));
        extras.metadata.push(("hitl.run".into(), about));
        return (extras, warnings);
    };
    about.insert("dataflow".into(), path.display().to_string());
    match overrides() {
        Ok(lines) if lines.is_empty() => {}
        Ok(lines) => {
            about.insert("overrides".into(), lines.join("\n"));
        }
        Err(e) => warnings.push(format!(
            "{e}: the command line's overrides are not recorded"
        )),
    }
    extras.metadata.push(("hitl.run".into(), about));
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) => {
            warnings.push(format!("cannot read the dataflow {}: {e}", path.display()));
            return (extras, warnings);
        }
    };
    extras.attachments.push((
        "dataflow.yaml".into(),
        "application/yaml".into(),
        Arc::new(text.into_bytes()),
    ));
    let flow_params = match flow_params() {
        Ok(flow_params) => flow_params,
        Err(e) => {
            warnings.push(format!(
                "{e}: the operators' params and models are not recorded"
            ));
            return (extras, warnings);
        }
    };
    // Model paths in params are relative to the flow file's directory, as `up` resolves them.
    let base = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut params = BTreeMap::new();
    let mut models = Vec::new();
    for (id, op_params) in &flow_params {
        params.insert(id.clone(), op_params.to_string());
        onnx_paths(op_params, &mut models);
    }
    extras.metadata.push(("hitl.params".into(), params));
    models.sort();
    models.dedup();
    for model in models {
        match std::fs::read(base.join(&model)) {
            Ok(bytes) => extras
                .attachments
                .push((model, ONNX_MEDIA_TYPE.into(), Arc::new(bytes))),
            Err(e) => warnings.push(format!("cannot read model {model}: {e}")),
        }
    }
    (extras, warnings)
}

/// What the command line changed in the flow, as `up` handed it over in
/// [`FLOW_OVERRIDES_ENV_VAR`] (unset: nothing).
pub fn overrides() -> Result<Vec<String>, String> {
    match std::env::var(FLOW_OVERRIDES_ENV_VAR) {
        Ok(text) => serde_json::from_str(&text)
            .map_err(|e| format!("{FLOW_OVERRIDES_ENV_VAR} is not a JSON list of lines: {e}")),
        Err(_) => Ok(Vec::new()),
    }
}

/// Every operator's params, as `up` handed them over in [`FLOW_PARAMS_ENV_VAR`].
fn flow_params() -> Result<serde_json::Map<String, serde_json::Value>, String> {
    let text = std::env::var(FLOW_PARAMS_ENV_VAR)
        .map_err(|_| format!("{FLOW_PARAMS_ENV_VAR} is not set"))?;
    serde_json::from_str(&text)
        .map_err(|e| format!("{FLOW_PARAMS_ENV_VAR} is not a JSON object of params: {e}"))
}

/// Every string in `params` that names an `.onnx` file.
fn onnx_paths(params: &serde_json::Value, into: &mut Vec<String>) {
    match params {
        serde_json::Value::String(s) if s.ends_with(".onnx") => into.push(s.clone()),
        serde_json::Value::Array(items) => items.iter().for_each(|v| onnx_paths(v, into)),
        serde_json::Value::Object(map) => map.values().for_each(|v| onnx_paths(v, into)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_names_sort_by_time() {
        assert_eq!(run_name(0, "f"), "1970-01-01T00-00-00Z-f");
        // 2024-02-29 23:59:59 UTC, a leap day.
        assert_eq!(
            run_name(1_709_251_199_000_000_000, "f"),
            "2024-02-29T23-59-59Z-f"
        );
        assert_eq!(
            run_name(u64::MAX, "f").len(),
            "2554-07-21T23-34-33Z-f".len()
        );
    }

    #[test]
    fn models_are_found_anywhere_in_params() {
        let params = serde_json::json!({ "model": "a.onnx", "x": [{ "m": "b.onnx" }, "c.txt"] });
        let mut found = Vec::new();
        onnx_paths(&params, &mut found);
        assert_eq!(found, ["a.onnx", "b.onnx"]);
    }
}
