//! Params read and changed while an operator runs (`hitl-flow param`): every node answers
//! `param/get` with its params as they are now and which of them may change; an operator that
//! makes a [`LiveParams`] also takes `param/set`, checked exactly as the flow file's params are
//! (the kind's own `configure`), so a refused value leaves the running one in place.

use std::{
    path::Path,
    sync::{Arc, Mutex, MutexGuard},
};

use serde::{de::DeserializeOwned, Deserialize, Serialize};
use zenoh::{query::Query, Wait};

use crate::{params::parse_params, Node, ParamsError, Request};

/// The params as they are now, and which may change: shared by the node's `param/get` answer
/// (on Zenoh's thread) and its [`LiveParams`].
#[derive(Debug, Default)]
pub(crate) struct ParamsState {
    pub current: serde_json::Value,
    pub live: Vec<String>,
}

pub(crate) type SharedParams = Arc<Mutex<ParamsState>>;

pub(crate) fn lock(state: &SharedParams) -> MutexGuard<'_, ParamsState> {
    state
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// What `param/get` answers.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ParamsReply {
    pub ok: bool,
    /// Every param as the operator runs with it now.
    pub params: serde_json::Value,
    /// The params `param/set` may change (top-level names); empty: none.
    pub live: Vec<String>,
}

/// What `param/set` takes: one param (`a` or a field `a.b`) and its new value.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SetParam {
    pub param: String,
    pub value: serde_json::Value,
}

/// What `param/set` answers when the value was taken.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ParamSet {
    pub ok: bool,
    pub param: String,
    pub previous: serde_json::Value,
    pub value: serde_json::Value,
}

pub(crate) fn answer_get(query: &Query, key: &str, state: &SharedParams) {
    let reply = {
        let state = lock(state);
        ParamsReply {
            ok: true,
            params: state.current.clone(),
            live: state.live.clone(),
        }
    };
    let body = serde_json::to_vec(&reply).unwrap_or_default();
    let _ = query.reply(key, body).wait();
}

/// The params of an operator that may change while it runs, and how a change is checked: `P`
/// is its params type, `configure` its kind's [`crate::Operator::configure`].
pub struct LiveParams<P, S> {
    state: SharedParams,
    live: &'static [&'static str],
    configure: fn(P, &Path) -> Result<S, ParamsError>,
}

impl<P: DeserializeOwned + schemars::JsonSchema, S> LiveParams<P, S> {
    /// Declares `live` (top-level param names) changeable; answer `param/set` requests
    /// ([`crate::keys::PARAM_SET`], with [`crate::Events::control`]) with [`LiveParams::set`].
    pub fn new(
        node: &Node,
        live: &'static [&'static str],
        configure: fn(P, &Path) -> Result<S, ParamsError>,
    ) -> Self {
        let state = node.params_state();
        lock(&state).live = live.iter().map(|name| (*name).to_owned()).collect();
        LiveParams {
            state,
            live,
            configure,
        }
    }

    /// Takes a `param/set` request: the new config when the value is live and passes the kind's
    /// checks (answered `ok`, logged), else `None` (answered with why; nothing changes).
    pub fn set(&mut self, request: Request) -> Option<S> {
        match self.try_set(&request) {
            Ok((settings, answer)) => {
                tracing::info!(
                    "param {}: {} → {} (param set)",
                    answer.param,
                    answer.previous,
                    answer.value
                );
                request.reply(&answer);
                Some(settings)
            }
            Err(why) => {
                tracing::warn!("param set refused: {why}");
                request.refuse(why);
                None
            }
        }
    }

    fn try_set(&self, request: &Request) -> Result<(S, ParamSet), String> {
        let change: SetParam = request.json().map_err(|e| {
            format!("not a param change ({{\"param\": NAME, \"value\": VALUE}}): {e}")
        })?;
        let top = change.param.split('.').next().unwrap_or_default();
        if !self.live.contains(&top) {
            return Err(match self.live.is_empty() {
                true => format!("param '{}' cannot change while the operator runs (none of its params can): change it in the flow and restart", change.param),
                false => format!(
                    "param '{}' cannot change while the operator runs; these can: {}",
                    change.param,
                    self.live.join(", ")
                ),
            });
        }
        let mut candidate = lock(&self.state).current.clone();
        let previous =
            replace(&mut candidate, &change.param, change.value.clone()).ok_or_else(|| {
                format!(
                    "param '{}': a field inside a value that is not a mapping",
                    change.param
                )
            })?;
        let params = parse_params::<P>(&candidate).map_err(|e| format!("{e}; kept {previous}"))?;
        let settings = (self.configure)(params, Path::new("."))
            .map_err(|e| format!("{e}; kept {previous}"))?;
        lock(&self.state).current = candidate;
        Ok((
            settings,
            ParamSet {
                ok: true,
                param: change.param,
                previous,
                value: change.value,
            },
        ))
    }
}

/// Sets the dotted `path` of `params` to `value` (making the mappings on the way); the value it
/// had (`null` if none), or `None` when the path goes through something that is not a mapping.
fn replace(
    params: &mut serde_json::Value,
    path: &str,
    value: serde_json::Value,
) -> Option<serde_json::Value> {
    if params.is_null() {
        *params = serde_json::json!({});
    }
    let mut at = params;
    let mut fields = path.split('.').peekable();
    while let Some(field) = fields.next() {
        let map = at.as_object_mut()?;
        if fields.peek().is_none() {
            return Some(map.insert(field.to_owned(), value).unwrap_or_default());
        }
        at = map
            .entry(field.to_owned())
            .or_insert_with(|| serde_json::json!({}));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::replace;
    use serde_json::json;

    #[test]
    fn replace_sets_a_field_and_returns_what_was_there() {
        let mut params = json!({ "a": 1, "b": { "c": 2 } });
        assert_eq!(replace(&mut params, "a", json!(5)), Some(json!(1)));
        assert_eq!(replace(&mut params, "b.c", json!(3)), Some(json!(2)));
        assert_eq!(replace(&mut params, "d", json!(true)), Some(json!(null)));
        assert_eq!(params, json!({ "a": 5, "b": { "c": 3 }, "d": true }));
        assert_eq!(replace(&mut params, "a.x", json!(0)), None, "a is a number");
    }
}
