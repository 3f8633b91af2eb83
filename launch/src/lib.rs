#![doc = include_str!("../README.md")]

pub mod agent;
pub mod host;
pub mod remote;
pub mod security;
pub mod self_check;
pub mod spec;
pub mod supervise;
pub mod up;
