//! What an operator refused from its peers: any peer on the network can send a well-typed but
//! absurd message (a 0×0 image, a NaN, a million-element vector), and the operator drops it.
//! Dropping is never silent: each input's drops are counted and warned about, rate-limited, so
//! a peer flooding garbage cannot flood the log.

use std::fmt::Display;

use crate::Throttle;

/// Per-input counts of dropped messages, with the rate-limited warning.
///
/// (docs/operators.md shows this example; a test keeps the two equal.)
///
/// ```
/// use hitl_sdk::Rejects;
///
/// let mut rejects = Rejects::default();
/// let values = [0.5_f32, f32::NAN];
/// if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
///     // input 'features': dropped a message, values[1] is not finite (1 dropped so far)
///     rejects.reject("features", format!("values[{bad}] is not finite"));
/// }
/// assert_eq!(rejects.summary().as_deref(), Some("dropped 1 absurd messages: 1 on features"));
/// ```
#[derive(Debug, Default, Clone)]
pub struct Rejects {
    // Few inputs per operator: a vector in first-drop order reads better than a map.
    by_input: Vec<(String, Throttle)>,
}

impl Rejects {
    /// Counts one message dropped from `input` for `reason`, warning on the 1st, 2nd, 4th…
    pub fn reject(&mut self, input: &str, reason: impl Display) {
        let index = match self.by_input.iter().position(|(name, _)| name == input) {
            Some(index) => index,
            None => {
                self.by_input.push((input.to_owned(), Throttle::default()));
                self.by_input.len() - 1
            }
        };
        let Some((_, throttle)) = self.by_input.get_mut(index) else {
            return;
        };
        if let Some(count) = throttle.hit() {
            tracing::warn!("input '{input}': dropped a message, {reason} ({count} dropped so far)");
        }
    }

    /// Messages dropped from `input` so far.
    pub fn count(&self, input: &str) -> u64 {
        self.by_input
            .iter()
            .find(|(name, _)| name == input)
            .map_or(0, |(_, throttle)| throttle.count())
    }

    /// Messages dropped from all inputs so far.
    pub fn total(&self) -> u64 {
        self.by_input
            .iter()
            .map(|(_, throttle)| throttle.count())
            .fold(0, u64::saturating_add)
    }

    /// One line for the operator's final log ("dropped 5 absurd messages: 3 on image, 2 on
    /// features"), or `None` when nothing was dropped.
    pub fn summary(&self) -> Option<String> {
        if self.by_input.is_empty() {
            return None;
        }
        let parts: Vec<String> = self
            .by_input
            .iter()
            .map(|(name, throttle)| format!("{} on {name}", throttle.count()))
            .collect();
        Some(format!(
            "dropped {} absurd messages: {}",
            self.total(),
            parts.join(", ")
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::Rejects;

    #[test]
    fn counts_per_input_in_first_drop_order() {
        let mut rejects = Rejects::default();
        assert_eq!(rejects.summary(), None);
        for _ in 0..3 {
            rejects.reject("features", "NaN at values[0]");
        }
        rejects.reject("image", "0×0");
        assert_eq!((rejects.count("features"), rejects.count("image")), (3, 1));
        assert_eq!(rejects.count("state"), 0);
        assert_eq!(
            rejects.summary().as_deref(),
            Some("dropped 4 absurd messages: 3 on features, 1 on image")
        );
    }
}
