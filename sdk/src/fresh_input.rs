//! [`Freshness`] applied to one input: the sender's clock followed, refusals counted and told.

use std::time::Duration;

use hitl_schemas::Header;

use crate::{fresh::Freshness, Node, NodeError, RemoteClock, Stale, Throttle};

/// An input whose messages are acted on once and only while fresh (see [`Freshness`]) — the
/// vehicle's commands, the human's input at the arbiter. The operator asks [`Self::admit`] of
/// each message before it acts on it; a refused one is as if it never came, so it feeds no
/// watchdog.
///
/// (docs/operators.md shows this example; a test keeps the two equal.)
///
/// ```no_run
/// use std::time::Duration;
/// use hitl_sdk::{FreshInput, Node, NodeError};
/// use hitl_schemas::VehicleCommand;
///
/// fn run(node: Node) -> Result<(), NodeError> {
///     let mut commands = node.input::<VehicleCommand>("command")?;
///     let mut fresh = FreshInput::new(&node, "command", Duration::from_millis(250))?;
///     while let Some(event) = commands.next_event() {
///         if fresh.admit(&event.value.header, event.received_ns) {
///             // act on event.value
///         }
///     }
///     Ok(())
/// }
/// ```
pub struct FreshInput {
    input: String,
    max_age: Duration,
    freshness: Freshness,
    clock: RemoteClock,
    refused: Throttle,
    /// Refused because the sender's clock had not answered yet (the first moments of a flow):
    /// counted, told once when the clock answers, never warned about one by one.
    before_clock: u64,
}

impl FreshInput {
    /// For input `input` of `node`, acting on messages at most `max_age` old. The sender is the
    /// operator whose output the input is wired to; its clock is followed from now on. Errors
    /// if the input is not wired.
    pub fn new(node: &Node, input: &str, max_age: Duration) -> Result<FreshInput, NodeError> {
        Ok(FreshInput {
            input: input.to_owned(),
            max_age,
            freshness: Freshness::new(max_age),
            clock: node.sender_clock(input)?,
            refused: Throttle::default(),
            before_clock: 0,
        })
    }

    /// Whether to act on the message with `header`, received at `received_ns`. A refusal is
    /// counted and logged (the 1st, 2nd, 4th… time).
    pub fn admit(&mut self, header: &Header, received_ns: u64) -> bool {
        let offset = self.clock.offset();
        match self.freshness.check(header, received_ns, offset) {
            Ok(()) => {
                if self.before_clock > 0 {
                    tracing::info!(
                        "input '{}': acting from seq {} on; {} message(s) came before the \
                         sender's clock answered and were not acted on",
                        self.input,
                        header.seq,
                        self.before_clock
                    );
                    self.before_clock = 0;
                }
                true
            }
            Err(Stale::ClockUnknown) => {
                self.before_clock += 1;
                // A sender's clock answers within milliseconds of its start; a second of its
                // messages without one is worth saying (then at each doubling).
                if self.before_clock >= 64 && self.before_clock.is_power_of_two() {
                    tracing::warn!(
                        "input '{}': {} message(s) not acted on: the clock of '{}' has not \
                         answered yet (is it an SDK operator? does the flow's access allow \
                         reading clocks?)",
                        self.input,
                        self.before_clock,
                        self.clock.operator()
                    );
                }
                false
            }
            Err(stale) => {
                if let Some(count) = self.refused.hit() {
                    tracing::warn!(
                        "input '{}': dropped a message, seq {} of stream {:016x}: {stale} (acted \
                         on: each message once, at most {} ms old; {count} dropped so far)",
                        self.input,
                        header.seq,
                        header.stream,
                        self.max_age.as_millis()
                    );
                }
                false
            }
        }
    }

    /// Messages refused so far (those before the sender's clock answered not included).
    pub fn refused(&self) -> u64 {
        self.refused.count()
    }

    /// The line for the operator's final log, if anything was refused.
    pub fn summary(&self) -> Option<String> {
        let refused = self.refused.count();
        (refused > 0).then(|| {
            format!(
                "input '{}': {refused} message(s) not acted on (replayed, repeated or stale)",
                self.input
            )
        })
    }
}
