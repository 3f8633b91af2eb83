#![doc = include_str!("../README.md")]

pub mod decode;
pub mod encode;
pub mod gaps;
pub mod manifest;
pub mod read;
pub mod runs;
pub mod walk;
