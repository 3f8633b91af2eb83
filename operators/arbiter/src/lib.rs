//! `arbiter`: the safety core (DESIGN §6). Work in progress.
