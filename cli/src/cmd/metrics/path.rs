//! What SPL needs from an episode's recording: the path the vehicle flew and the straight line
//! it could have flown, from the ground-truth poses the sim publishes (`/<sim>/pose`, type
//! `Pose`). A file whose writer died is read up to where it ends.

use std::{collections::BTreeSet, path::Path};

use anyhow::Context;
use mcap::records::Record;

use hitl_recording::walk;

/// The flown path length and the straight-line distance from the first pose to the last.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flown {
    pub path_m: f64,
    pub straight_m: f64,
}

/// `None` when the file holds no vehicle pose (a flow without a sim, or nothing recorded).
pub fn of_file(file: &Path) -> anyhow::Result<Option<Flown>> {
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    // Channels of the vehicle's ground-truth pose, as they are read.
    let mut pose_channels = BTreeSet::new();
    let mut positions = Vec::new();
    // A file cut short by a crash is read up to the damage (as export and recover read it):
    // what came before counts.
    walk::walk::<anyhow::Error>(
        &bytes,
        &mut |record| {
            match record {
                Record::Channel(channel) => {
                    let is_pose = channel.metadata.get("hitl.type").map(String::as_str)
                        == Some("Pose")
                        && channel.topic.ends_with("/pose");
                    if is_pose {
                        pose_channels.insert(channel.id);
                    }
                }
                Record::Message { header, data } if pose_channels.contains(&header.channel_id) => {
                    positions.extend(position(&data));
                }
                _ => {}
            }
            Ok(())
        },
        &mut |_| {},
    )
    .with_context(|| format!("{} is not an MCAP file", file.display()))?;
    Ok(flown(&positions))
}

fn position(json: &[u8]) -> Option<[f64; 3]> {
    let value: serde_json::Value = serde_json::from_slice(json).ok()?;
    let p = value.get("position_m")?.as_array()?;
    let mut out = [0.0; 3];
    for (slot, v) in out.iter_mut().zip(p) {
        *slot = v.as_f64().filter(|x| x.is_finite())?;
    }
    Some(out)
}

/// Path and straight-line length of a sequence of positions.
pub fn flown(positions: &[[f64; 3]]) -> Option<Flown> {
    let (first, last) = (positions.first()?, positions.last()?);
    let path_m = positions.windows(2).map(|w| distance(&w[0], &w[1])).sum();
    Some(Flown {
        path_m,
        straight_m: distance(first, last),
    })
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_detour_is_longer_than_the_straight_line() {
        let square = [[0.0, 0.0, 1.0], [3.0, 0.0, 1.0], [3.0, 4.0, 1.0]];
        let f = flown(&square).unwrap_or(Flown {
            path_m: 0.0,
            straight_m: 0.0,
        });
        assert!((f.path_m - 7.0).abs() < 1e-12 && (f.straight_m - 5.0).abs() < 1e-12);
        assert_eq!(flown(&[]), None);
    }
}
