//! `arbiter`: the safety core between the human, the policy and the vehicle (DESIGN §6). Its
//! decisions are a pure state machine ([`machine`]); docs/arbiter.md describes it.

pub mod machine;

pub use machine::{
    policy_axes, Arbiter, Config, HumanSample, Input, Limits, Peer, PolicySample, SaveAck, State,
    Step, Trigger, CLOCK_SLACK_NS, TRANSITIONS,
};

mod shell;

/// The operator (`op: arbiter`); the machine is [`machine::Arbiter`].
pub use shell::{Arbiter as ArbiterOperator, Params, Settings};
