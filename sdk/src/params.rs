use serde::de::DeserializeOwned;

/// An operator's `params:` do not fit its params type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParamsError {
    #[error("unknown param '{path}' (known: {known})")]
    Unknown { path: String, known: String },
    #[error("param '{path}': {message}")]
    Invalid { path: String, message: String },
}

impl ParamsError {
    /// The param at `path` (dotted: `limits.vertical_m_s`) is wrong: `message` says how.
    pub fn invalid(path: &str, message: String) -> ParamsError {
        ParamsError::Invalid {
            path: path.into(),
            message,
        }
    }

    /// Dotted path of the offending param (`""` for the params map itself).
    pub fn path(&self) -> &str {
        match self {
            ParamsError::Unknown { path, .. } | ParamsError::Invalid { path, .. } => path,
        }
    }
}

/// Deserialises params strictly: unknown keys are errors whatever the type's serde attributes,
/// and every error names the path of the param at fault. `check` and the operator itself both go
/// through here, so what passes `check` is what the operator accepts.
pub fn parse_params<P: DeserializeOwned + schemars::JsonSchema>(
    value: &serde_json::Value,
) -> Result<P, ParamsError> {
    let mut unknown = Vec::new();
    let value = if value.is_null() {
        serde_json::Value::Object(Default::default())
    } else {
        value.clone()
    };
    let mut record = |path: serde_ignored::Path<'_>| unknown.push(path.to_string());
    let ignoring = serde_ignored::Deserializer::new(&value, &mut record);
    let parsed: Result<P, _> = serde_path_to_error::deserialize(ignoring);
    let parsed = parsed.map_err(|e| {
        let path = e.path().to_string();
        ParamsError::Invalid {
            path: if path == "." { String::new() } else { path },
            message: e.into_inner().to_string(),
        }
    })?;
    if let Some(path) = unknown.into_iter().next() {
        return Err(ParamsError::Unknown {
            path,
            known: known_params::<P>(),
        });
    }
    Ok(parsed)
}

fn known_params<P: schemars::JsonSchema>() -> String {
    let schema = serde_json::to_value(schemars::schema_for!(P)).unwrap_or_default();
    let names: Vec<String> = schema["properties"]
        .as_object()
        .map(|properties| properties.keys().cloned().collect())
        .unwrap_or_default();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

/// A duration param given in seconds: finite, ≥ `min` and < `max` (the conversion is fallible,
/// so `1e20` or `NaN` is an error naming the field, never a panic).
pub fn seconds_param(
    field: &str,
    seconds: f64,
    range: std::ops::Range<std::time::Duration>,
) -> Result<std::time::Duration, ParamsError> {
    std::time::Duration::try_from_secs_f64(seconds)
        .ok()
        .filter(|d| range.contains(d))
        .ok_or_else(|| ParamsError::Invalid {
            path: field.into(),
            message: format!(
                "must be seconds in [{}, {}), got {seconds}",
                range.start.as_secs_f64(),
                range.end.as_secs_f64()
            ),
        })
}

/// A timeout or deadline param in seconds: at least 1 ms (shorter than any loop of a flow can
/// notice) and under a day — what every vehicle driver's and device's `*_timeout_s` and
/// `*_max_age_s` takes.
pub fn timeout_param(field: &str, seconds: f64) -> Result<std::time::Duration, ParamsError> {
    use std::time::Duration;
    seconds_param(
        field,
        seconds,
        Duration::from_millis(1)..Duration::from_secs(86_400),
    )
}

/// A number param within `range` (NaN never is), returned as given.
pub fn range_param(
    field: &str,
    value: f64,
    range: std::ops::RangeInclusive<f64>,
) -> Result<f64, ParamsError> {
    if range.contains(&value) {
        return Ok(value);
    }
    Err(ParamsError::invalid(
        field,
        format!(
            "must be in [{}, {}], got {value}",
            range.start(),
            range.end()
        ),
    ))
}

/// How long a source's start barrier ([`crate::Output::wait_for_consumer`]) waits for a first
/// consumer when its params do not say: 10 s, time for the consumers started with the flow to
/// subscribe on a loaded machine, short enough that a flow without one starts anyway.
pub const DEFAULT_CONSUMER_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// [`DEFAULT_CONSUMER_WAIT`] in seconds, the default of a params field such as the ticker's
/// `wait_for_subscribers_s`.
pub const DEFAULT_CONSUMER_WAIT_S: f64 = DEFAULT_CONSUMER_WAIT.as_secs_f64();

/// The start barrier's bound from params field `field` in seconds: in [0, 1 day) (0: do not
/// wait).
pub fn consumer_wait_param(field: &str, seconds: f64) -> Result<std::time::Duration, ParamsError> {
    let day = std::time::Duration::ZERO..std::time::Duration::from_secs(86_400);
    seconds_param(field, seconds, day)
}

/// The period of a rate param given in Hz, which must be in (0, `max_hz`].
pub fn rate_param(field: &str, hz: f64, max_hz: f64) -> Result<std::time::Duration, ParamsError> {
    std::time::Duration::try_from_secs_f64(1.0 / hz)
        .ok()
        .filter(|p| !p.is_zero() && hz <= max_hz)
        .ok_or_else(|| ParamsError::Invalid {
            path: field.into(),
            message: format!("must be a rate in (0, {max_hz}] per second, got {hz}"),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;
    use serde_json::json;

    #[derive(Debug, Deserialize, schemars::JsonSchema, PartialEq)]
    #[serde(default)]
    struct Params {
        rate_hz: f64,
        count: Option<u64>,
    }
    impl Default for Params {
        fn default() -> Self {
            Params {
                rate_hz: 10.0,
                count: None,
            }
        }
    }

    #[test]
    fn defaults_fill_missing_params() {
        let params: Params = parse_params(&json!({ "count": 3 })).unwrap();
        assert_eq!(
            params,
            Params {
                rate_hz: 10.0,
                count: Some(3)
            }
        );
        let params: Params = parse_params(&serde_json::Value::Null).unwrap();
        assert_eq!(params, Params::default());
    }

    #[test]
    fn unknown_param_is_named_with_the_known_ones() {
        let err = parse_params::<Params>(&json!({ "rate": 3 })).unwrap_err();
        assert_eq!(err.path(), "rate");
        assert!(err.to_string().contains("known: count, rate_hz"), "{err}");
    }

    #[test]
    fn wrong_type_names_the_path() {
        let err = parse_params::<Params>(&json!({ "rate_hz": "fast" })).unwrap_err();
        assert_eq!(err.path(), "rate_hz");
    }

    #[test]
    fn duration_and_rate_params_refuse_what_would_panic() {
        use std::time::Duration;
        let hour = Duration::ZERO..Duration::from_secs(3600);
        assert_eq!(
            seconds_param("t", 0.5, hour.clone()).unwrap(),
            Duration::from_millis(500)
        );
        for bad in [1e20, -1.0, f64::NAN, f64::INFINITY, 3600.0] {
            let error = seconds_param("t", bad, hour.clone()).unwrap_err();
            assert_eq!(error.path(), "t", "{bad}");
        }
        assert_eq!(
            rate_param("hz", 50.0, 1000.0).unwrap(),
            Duration::from_millis(20)
        );
        for bad in [0.0, -5.0, 1e-30, 1e30, f64::NAN, 1001.0] {
            assert_eq!(
                rate_param("hz", bad, 1000.0).unwrap_err().path(),
                "hz",
                "{bad}"
            );
        }
    }
}
