//! From an input's message type to a typed subscription: each type decodes as itself, and the
//! few that the manifest learns from (episode events, control ticks, policy actions and infos)
//! also say what they mean ([`Fact`]).

use hitl_schemas::*;
use hitl_sdk::{Events, NodeError};

use hitl_recording::encode::Body;

use crate::{ledger::Fact, writer::Report};

/// One message that arrived on the recorder's input number `index`.
pub struct Arrival {
    pub index: usize,
    pub header: Header,
    pub fact: Fact,
    pub body: Body,
}

/// What the recorder's loop waits on.
pub enum Ev {
    Message(Arrival),
    Writer(Report),
}

/// Every type [`subscribe`] knows; a test keeps it equal to the schemas registry.
#[cfg(test)]
pub const RECORDABLE: &[&str] = &[
    Tick::TYPE_NAME,
    Image::TYPE_NAME,
    Imu::TYPE_NAME,
    Pose::TYPE_NAME,
    Gaze::TYPE_NAME,
    FilteredGaze::TYPE_NAME,
    VehicleState::TYPE_NAME,
    VehicleCommand::TYPE_NAME,
    TagDetections::TYPE_NAME,
    Features::TYPE_NAME,
    PolicyAction::TYPE_NAME,
    PolicyInfo::TYPE_NAME,
    ModelFile::TYPE_NAME,
    HumanInput::TYPE_NAME,
    TaskStatus::TYPE_NAME,
    EpisodeEvent::TYPE_NAME,
    ControlTick::TYPE_NAME,
];

/// Subscribes input `name` as `type_name`; false for a type the recorder does not know.
pub fn subscribe(
    events: &mut Events<Ev>,
    name: &str,
    type_name: &str,
    index: usize,
) -> Result<bool, NodeError> {
    fn nothing<M>(_: &M) -> Fact {
        Fact::Nothing
    }
    // Streams are subscribed gap-free (their first 250 ms held, see `Events::input_gapless`),
    // so a gap in the manifest is a real loss. Not the sparse documents: the hold cannot help
    // them, and an episode's start held back would file its first ticks between episodes.
    let gapless = !matches!(
        type_name,
        EpisodeEvent::TYPE_NAME | ModelFile::TYPE_NAME | PolicyInfo::TYPE_NAME
    );
    match type_name {
        "Image" => {
            declare(events, name, gapless, move |image: Image| {
                Ev::Message(Arrival {
                    index,
                    header: image.header,
                    fact: Fact::Nothing,
                    body: Body::Image(image),
                })
            })?;
        }
        "ModelFile" => {
            declare(events, name, gapless, move |model: ModelFile| {
                Ev::Message(Arrival {
                    index,
                    header: model.header,
                    fact: Fact::Model {
                        model_id: model.model_id.clone(),
                        name: model.model_name.clone(),
                    },
                    body: Body::Model(model),
                })
            })?;
        }
        "EpisodeEvent" => {
            json::<EpisodeEvent>(events, name, gapless, index, |e| Fact::Episode(e.clone()))?
        }
        "ControlTick" => json::<ControlTick>(events, name, gapless, index, Fact::tick)?,
        "PolicyAction" => json::<PolicyAction>(events, name, gapless, index, Fact::action)?,
        "PolicyInfo" => json::<PolicyInfo>(events, name, gapless, index, |info| Fact::Model {
            model_id: info.model_id.clone(),
            name: info.model_name.clone(),
        })?,
        "Tick" => json::<Tick>(events, name, gapless, index, nothing)?,
        "Imu" => json::<Imu>(events, name, gapless, index, nothing)?,
        "Pose" => json::<Pose>(events, name, gapless, index, nothing)?,
        "Gaze" => json::<Gaze>(events, name, gapless, index, nothing)?,
        "FilteredGaze" => json::<FilteredGaze>(events, name, gapless, index, nothing)?,
        "VehicleState" => json::<VehicleState>(events, name, gapless, index, nothing)?,
        "VehicleCommand" => json::<VehicleCommand>(events, name, gapless, index, nothing)?,
        "TagDetections" => json::<TagDetections>(events, name, gapless, index, nothing)?,
        "Features" => json::<Features>(events, name, gapless, index, nothing)?,
        "HumanInput" => json::<HumanInput>(events, name, gapless, index, nothing)?,
        "TaskStatus" => json::<TaskStatus>(events, name, gapless, index, nothing)?,
        _ => return Ok(false),
    }
    Ok(true)
}

fn declare<M: Message>(
    events: &mut Events<Ev>,
    name: &str,
    gapless: bool,
    wrap: impl Fn(M) -> Ev + Send + 'static,
) -> Result<(), NodeError> {
    if gapless {
        events.input_gapless(name, wrap)?;
    } else {
        events.input(name, wrap)?;
    }
    Ok(())
}

fn json<M: Message>(
    events: &mut Events<Ev>,
    name: &str,
    gapless: bool,
    index: usize,
    fact: fn(&M) -> Fact,
) -> Result<(), NodeError> {
    declare(events, name, gapless, move |message: M| {
        Ev::Message(Arrival {
            index,
            header: *message.header(),
            fact: fact(&message),
            body: Body::Json(Box::new(message)),
        })
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_registry_type_is_recordable() {
        assert_eq!(
            super::RECORDABLE,
            hitl_schemas::registry::names().as_slice()
        );
    }
}
