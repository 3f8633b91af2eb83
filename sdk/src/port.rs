//! Typed port handles: an operator names each input and output once, as a constant, and every
//! use goes through it — the [`PortSpec`] its `inputs()`/`outputs()` list, the event loop's
//! subscription, the node's publisher. A name cannot be spelled two ways, a type cannot differ
//! between the declaration and the use, and an optional input can only be declared through
//! [`Events::on_if_wired`], which is where "is it wired?" is answered.
//!
//! ```no_run
//! use hitl_schemas::{HumanInput, TaskStatus, VehicleCommand};
//! use hitl_sdk::{In, Node, NodeError, Optional, Out, PortSpec};
//!
//! const HUMAN: In<HumanInput> = In::latest("human");
//! const TASK: In<TaskStatus, Optional> = In::every("task").optional();
//! const COMMAND: Out<VehicleCommand> = Out::new("command");
//!
//! /// What `Operator::inputs` returns: the same constants.
//! fn inputs() -> Vec<PortSpec> {
//!     vec![HUMAN.spec(), TASK.spec()]
//! }
//!
//! enum Ev { Human(HumanInput), Task(TaskStatus) }
//!
//! fn main() -> Result<(), NodeError> {
//!     let node = Node::from_env()?;
//!     let mut command = node.output_for(COMMAND)?;
//!     let mut events = node.events::<Ev>();
//!     events.on(HUMAN, Ev::Human)?; // required: an error if the dataflow does not wire it
//!     let judged = events.on_if_wired(TASK, Ev::Task)?; // optional: declared only when wired
//!     tracing::info!("task input {}", if judged { "wired" } else { "absent" });
//!     while let Some(event) = events.next() {
//!         if let Ev::Human(_) = event.value {
//!             command.send(VehicleCommand::default())?;
//!         }
//!     }
//!     Ok(())
//! }
//! ```
//!
//! Operators whose port names come from the YAML (the recorder's inputs, the player's outputs)
//! keep the string-named [`Node::input`], [`Node::output`] and [`Events::input`].

use std::marker::PhantomData;

use hitl_schemas::Message;

use crate::{Events, Input, InputMode, Node, NodeError, Output, PortSpec};

/// Marks an [`In`] the operator cannot run without (the default).
#[derive(Debug, Clone, Copy)]
pub struct Required;

/// Marks an [`In`] the operator runs without: made by [`In::optional`], declared with
/// [`Events::on_if_wired`].
#[derive(Debug, Clone, Copy)]
pub struct Optional;

/// [`Required`] or [`Optional`].
pub trait Need: sealed::Sealed {
    const REQUIRED: bool;
}

impl Need for Required {
    const REQUIRED: bool = true;
}

impl Need for Optional {
    const REQUIRED: bool = false;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::Required {}
    impl Sealed for super::Optional {}
}

/// An input port of messages `M`: its name, default buffering and whether the operator needs
/// it ([`Required`] or [`Optional`], in the type).
pub struct In<M, R = Required> {
    name: &'static str,
    mode: InputMode,
    gapless: bool,
    _type: PhantomData<fn() -> (M, R)>,
}

impl<M, R> Clone for In<M, R> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M, R> Copy for In<M, R> {}

impl<M: Message> In<M> {
    /// A required input that keeps only the newest message (control inputs, images).
    pub const fn latest(name: &'static str) -> Self {
        In {
            name,
            mode: InputMode::Latest,
            gapless: false,
            _type: PhantomData,
        }
    }

    /// A required input that queues every message.
    pub const fn every(name: &'static str) -> Self {
        In {
            mode: InputMode::Every,
            ..Self::latest(name)
        }
    }

    /// The operator runs without this input.
    pub const fn optional(self) -> In<M, Optional> {
        In {
            name: self.name,
            mode: self.mode,
            gapless: self.gapless,
            _type: PhantomData,
        }
    }
}

impl<M: Message, R: Need> In<M, R> {
    /// Delivered gap-free: the stream's first 250 ms are held so that a gap seen later is a real
    /// loss (see [`Events::input_gapless`]), for an operator that accounts for every message.
    /// Not for control inputs: the hold delays the stream's start.
    pub const fn gapless(self) -> Self {
        In {
            gapless: true,
            ..self
        }
    }

    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// What the launcher and `hitl-flow check` know of this input.
    pub const fn spec(&self) -> PortSpec {
        PortSpec {
            name: self.name,
            type_name: M::TYPE_NAME,
            mode: self.mode,
            required: R::REQUIRED,
        }
    }
}

/// An output port of messages `M`.
pub struct Out<M> {
    name: &'static str,
    _type: PhantomData<fn() -> M>,
}

impl<M> Clone for Out<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for Out<M> {}

impl<M: Message> Out<M> {
    pub const fn new(name: &'static str) -> Self {
        Out {
            name,
            _type: PhantomData,
        }
    }

    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// What the launcher and `hitl-flow check` know of this output.
    pub const fn spec(&self) -> PortSpec {
        PortSpec {
            name: self.name,
            type_name: M::TYPE_NAME,
            mode: InputMode::Latest,
            required: true,
        }
    }
}

impl<E: Send + 'static> Events<E> {
    /// Adds the required input `port`; `wrap` turns its messages into events. An error if the
    /// dataflow does not wire it (`hitl-flow check` refuses such a flow first).
    pub fn on<M: Message>(
        &mut self,
        port: In<M>,
        wrap: impl Fn(M) -> E + Send + 'static,
    ) -> Result<&mut Self, NodeError> {
        self.declare_input(port.name, wrap, port.gapless)
    }

    /// Adds the optional input `port` if the dataflow wires it; whether it did.
    pub fn on_if_wired<M: Message>(
        &mut self,
        port: In<M, Optional>,
        wrap: impl Fn(M) -> E + Send + 'static,
    ) -> Result<bool, NodeError> {
        if !self.wires(port.name) {
            return Ok(false);
        }
        self.declare_input(port.name, wrap, port.gapless)?;
        Ok(true)
    }
}

impl Node {
    /// The required input `port`, read on its own (see [`Node::input`]).
    pub fn input_for<M: Message>(&self, port: In<M>) -> Result<Input<M>, NodeError> {
        Input::declare(self.events(), port.name, port.gapless)
    }

    /// The output `port`.
    pub fn output_for<M: Message>(&self, port: Out<M>) -> Result<Output<M>, NodeError> {
        self.output(port.name)
    }

    /// Whether the dataflow wires the optional input `port`, for what must be decided before
    /// the event loop declares it (the arbiter's machine waits for a recorder's
    /// acknowledgement only if its `saved` input is wired).
    pub fn is_wired<M: Message>(&self, port: In<M, Optional>) -> bool {
        self.has_input(port.name)
    }
}

#[cfg(test)]
mod tests {
    use hitl_schemas::{EpisodeEvent, Tick};

    use super::*;

    const TICK: In<Tick> = In::every("tick").gapless();
    const SAVED: In<EpisodeEvent, Optional> = In::every("saved").optional();
    const OUT: Out<Tick> = Out::new("tick");

    #[test]
    fn a_handle_gives_the_spec_the_string_api_gave() {
        assert_eq!(TICK.spec(), PortSpec::of::<Tick>("tick").every());
        assert_eq!(
            SAVED.spec(),
            PortSpec::of::<EpisodeEvent>("saved").every().optional()
        );
        assert_eq!(OUT.spec(), PortSpec::of::<Tick>("tick"));
        assert_eq!(
            In::<Tick>::latest("t").optional().spec(),
            PortSpec::of::<Tick>("t").optional()
        );
        const { assert!(TICK.gapless && !SAVED.gapless) };
    }
}
