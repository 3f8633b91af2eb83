//! Provenance: the way a message came, from the moment its origin was valid (a frame's
//! exposure, a stick's movement) through every operator that computed something from it.
//!
//! The SDK fills it in: an output appends its operator's [`Hop`] to each chained message it
//! sends, and `send_from` starts that message's chain as a copy of the chain of the message it
//! was computed from. No stage names fields of its own, so a new stage (a filter, a second
//! detector) shows up in the chain without a schema change.

use std::fmt;

use schemars::JsonSchema;
use serde::{
    de::{self, SeqAccess, Visitor},
    Deserialize, Deserializer, Serialize,
};

/// One operator a message passed through.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Hop {
    /// The operator's name in the dataflow (at most [`Chain::MAX_OPERATOR_BYTES`]: a longer
    /// one is refused on decoding, as no SDK sends one).
    #[serde(deserialize_with = "bounded_name")]
    pub operator: String,
    /// The `header.seq` of the message this operator sent.
    pub seq: u64,
    /// When what it was computed from arrived (ns since the Unix epoch); 0 where this operator
    /// is the chain's origin.
    pub received_ns: u64,
    /// When it sent the message: stamped as the SDK takes it to send, before encoding it (the
    /// encoding falls in the next hop's wait).
    pub sent_ns: u64,
}

/// A message's provenance: its origin's stamp and each hop since, oldest first. The last hop
/// is the sender's.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Chain {
    /// When the origin was valid (the first message's `header.stamp_ns`).
    pub origin_ns: u64,
    /// At most [`Chain::MAX_HOPS`]: a longer list is refused on decoding after its length, so a
    /// peer's thousand-hop chain costs a receiver nothing to refuse.
    #[serde(deserialize_with = "bounded_hops")]
    pub hops: Vec<Hop>,
}

impl Chain {
    /// The most hops a chain keeps: a longer one (a loop in a flow, or a peer's absurd message)
    /// loses its oldest hops after the first, so a chain never grows without bound.
    pub const MAX_HOPS: usize = 16;
    /// The longest operator name a hop keeps (bytes): flow files name operators in a few
    /// characters; a peer's megabyte name is cut, so a chain stays small enough for every type
    /// that carries it on (a `VehicleCommand` decodes at most 64 KiB).
    pub const MAX_OPERATOR_BYTES: usize = 64;

    /// A chain that begins at `origin_ns`, with no hop yet.
    pub fn starting(origin_ns: u64) -> Chain {
        Chain {
            origin_ns,
            hops: Vec::new(),
        }
    }

    /// This chain continued by `hop`, within [`Chain::MAX_HOPS`] (the origin's hop is kept).
    pub fn extended(mut self, hop: Hop) -> Chain {
        let keep = Chain::MAX_HOPS - 1;
        if self.hops.len() > keep {
            // Drop the oldest after the origin's: hops[1..] keeps its last keep - 1.
            let excess = self.hops.len() - keep;
            self.hops.drain(1..=excess);
        }
        self.hops.push(hop);
        for hop in &mut self.hops {
            cut(&mut hop.operator, Chain::MAX_OPERATOR_BYTES);
        }
        self
    }

    /// The hop of `operator`, the latest if it appears more than once.
    pub fn hop(&self, operator: &str) -> Option<&Hop> {
        self.hops.iter().rev().find(|h| h.operator == operator)
    }

    /// From the origin to the last hop's send, ns (0 for a chain without hops, or stamps that
    /// run backwards).
    pub fn total_ns(&self) -> u64 {
        self.hops
            .last()
            .map_or(0, |last| last.sent_ns.saturating_sub(self.origin_ns))
    }

    /// Where the time went, stage by stage: for each hop, the wait before it (transit and
    /// queueing: from the previous hop's send, or the origin, to this hop's receipt) and the
    /// time it took (receipt to send). The origin's hop has no receipt: all its time is its
    /// own (rendering, capture, reading a device).
    pub fn stages(&self) -> Vec<Stage<'_>> {
        let mut previous_sent = self.origin_ns;
        self.hops
            .iter()
            .map(|hop| {
                let (waited_ns, took_ns) = if hop.received_ns == 0 {
                    (0, hop.sent_ns.saturating_sub(previous_sent))
                } else {
                    (
                        hop.received_ns.saturating_sub(previous_sent),
                        hop.sent_ns.saturating_sub(hop.received_ns),
                    )
                };
                previous_sent = hop.sent_ns;
                Stage {
                    operator: &hop.operator,
                    waited_ns,
                    took_ns,
                }
            })
            .collect()
    }
}

fn bounded_hops<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<Hop>, D::Error> {
    struct Hops;
    impl<'de> Visitor<'de> for Hops {
        type Value = Vec<Hop>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "at most {} hops", Chain::MAX_HOPS)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<Hop>, A::Error> {
            if let Some(len) = seq.size_hint().filter(|&n| n > Chain::MAX_HOPS) {
                return Err(de::Error::invalid_length(len, &self));
            }
            let mut hops = Vec::new();
            while let Some(hop) = seq.next_element()? {
                if hops.len() == Chain::MAX_HOPS {
                    return Err(de::Error::invalid_length(Chain::MAX_HOPS + 1, &self));
                }
                hops.push(hop);
            }
            Ok(hops)
        }
    }
    deserializer.deserialize_seq(Hops)
}

fn bounded_name<'de, D: Deserializer<'de>>(deserializer: D) -> Result<String, D::Error> {
    let name = String::deserialize(deserializer)?;
    if name.len() > Chain::MAX_OPERATOR_BYTES {
        return Err(de::Error::invalid_length(
            name.len(),
            &"an operator name of at most 64 bytes",
        ));
    }
    Ok(name)
}

/// `name` within `max` bytes, cut at a character boundary.
fn cut(name: &mut String, max: usize) {
    if name.len() > max {
        let end = (0..=max)
            .rev()
            .find(|&i| name.is_char_boundary(i))
            .unwrap_or(0);
        name.truncate(end);
    }
}

/// One hop's share of a chain's time (see [`Chain::stages`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stage<'a> {
    pub operator: &'a str,
    /// Between the previous stage's send and this one's receipt: the link and the queues.
    pub waited_ns: u64,
    /// Between this stage's receipt and its send: its own work.
    pub took_ns: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hop(operator: &str, received_ns: u64, sent_ns: u64) -> Hop {
        Hop {
            operator: operator.into(),
            seq: 0,
            received_ns,
            sent_ns,
        }
    }

    #[test]
    fn stages_split_waiting_from_work() {
        let chain = Chain::starting(100)
            .extended(hop("sim", 0, 104))
            .extended(hop("apriltag", 105, 110))
            .extended(hop("policy", 112, 113));
        let stages: Vec<(&str, u64, u64)> = chain
            .stages()
            .iter()
            .map(|s| (s.operator, s.waited_ns, s.took_ns))
            .collect();
        assert_eq!(
            stages,
            vec![("sim", 0, 4), ("apriltag", 1, 5), ("policy", 2, 1)]
        );
        assert_eq!(chain.total_ns(), 13);
        assert_eq!(chain.hop("apriltag").map(|h| h.sent_ns), Some(110));
    }

    #[test]
    fn a_chain_never_grows_past_its_bound_and_keeps_its_origin() {
        let mut chain = Chain::starting(1).extended(hop("origin", 0, 2));
        for i in 0..100 {
            chain = chain.extended(hop(&format!("stage{i}"), 3, 4));
        }
        assert_eq!(chain.hops.len(), Chain::MAX_HOPS);
        assert_eq!(chain.hops[0].operator, "origin");
        assert_eq!(
            chain.hops.last().map(|h| h.operator.as_str()),
            Some("stage99")
        );
    }

    #[test]
    fn a_peers_long_operator_name_is_cut_at_a_character_boundary() {
        let long = Chain::starting(0).extended(hop(&"é".repeat(1_000_000), 0, 1));
        let name = &long.hops[0].operator;
        assert!(name.len() <= Chain::MAX_OPERATOR_BYTES && name.starts_with('é'));
    }

    #[test]
    fn a_chain_no_sdk_sends_is_refused_on_decoding() {
        let features = |chain: Chain| crate::Features {
            chain,
            ..crate::Features::default()
        };
        let mut long = Chain::starting(0);
        long.hops = (0..=Chain::MAX_HOPS as u64)
            .map(|i| hop("x", i, 1))
            .collect();
        let bytes = crate::encode(&features(long)).unwrap_or_default();
        let error = crate::decode::<crate::Features>(&bytes)
            .map(|_| ())
            .unwrap_err();
        assert!(error.to_string().contains("at most 16 hops"), "{error}");

        let mut named = Chain::starting(0);
        named.hops = vec![hop(&"n".repeat(65), 0, 1)];
        let bytes = crate::encode(&features(named)).unwrap_or_default();
        let error = crate::decode::<crate::Features>(&bytes)
            .map(|_| ())
            .unwrap_err();
        assert!(error.to_string().contains("64 bytes"), "{error}");

        let mut fine = Chain::starting(0);
        fine.hops = (0..Chain::MAX_HOPS as u64)
            .map(|i| hop("x", i, 1))
            .collect();
        let bytes = crate::encode(&features(fine.clone())).unwrap_or_default();
        assert_eq!(
            crate::decode::<crate::Features>(&bytes)
                .map(|f| f.chain)
                .ok(),
            Some(fine)
        );
    }

    #[test]
    fn stamps_that_run_backwards_give_zero_not_a_wrap() {
        let chain = Chain::starting(u64::MAX).extended(hop("a", 5, 1));
        assert_eq!(chain.total_ns(), 0);
        assert_eq!(chain.stages()[0].took_ns, 0);
    }
}
