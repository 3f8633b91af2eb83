//! Finds a NaN or infinity anywhere in a message, so the SDK can keep one from leaving an
//! operator: a receiver may trust that every float it is sent is finite.
//!
//! It walks the message through serde (no per-type code to forget when a field is added) and
//! stops at the first non-finite float; bytes (image pixels) are skipped without a look.

use std::fmt;

use serde::{ser, Serialize};

/// The path of the first non-finite float in `value` (`"action[2]"`, `"velocity.vx_m_s"`), or
/// `None` when every float is finite.
pub fn first_non_finite<T: Serialize + ?Sized>(value: &T) -> Option<String> {
    let mut walker = Walker { path: Vec::new() };
    match value.serialize(&mut walker) {
        Ok(()) => None,
        Err(Stop::Found(path)) => Some(path),
        // A type serde cannot walk cannot be encoded either; the encoder reports that.
        Err(Stop::Unwalkable) => None,
    }
}

enum Step {
    Field(&'static str),
    Index(usize),
}

struct Walker {
    path: Vec<Step>,
}

impl Walker {
    fn float(&self, value: f64) -> Result<(), Stop> {
        if value.is_finite() {
            return Ok(());
        }
        let mut path = String::new();
        for step in &self.path {
            match step {
                Step::Field(name) if path.is_empty() => path.push_str(name),
                Step::Field(name) => {
                    path.push('.');
                    path.push_str(name);
                }
                Step::Index(index) => path.push_str(&format!("[{index}]")),
            }
        }
        if path.is_empty() {
            path.push_str("(the value itself)");
        }
        Err(Stop::Found(path))
    }

    fn visit<T: Serialize + ?Sized>(&mut self, step: Step, value: &T) -> Result<(), Stop> {
        self.path.push(step);
        let result = value.serialize(&mut *self);
        self.path.pop();
        result
    }
}

#[derive(Debug)]
enum Stop {
    Found(String),
    Unwalkable,
}

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stop::Found(path) => write!(f, "non-finite float at {path}"),
            Stop::Unwalkable => f.write_str("not serializable"),
        }
    }
}

impl std::error::Error for Stop {}

impl ser::Error for Stop {
    fn custom<T: fmt::Display>(_msg: T) -> Self {
        Stop::Unwalkable
    }
}

macro_rules! ignore {
    ($($method:ident($ty:ty)),* $(,)?) => {
        $(fn $method(self, _value: $ty) -> Result<(), Stop> { Ok(()) })*
    };
}

impl<'a> ser::Serializer for &'a mut Walker {
    type Ok = ();
    type Error = Stop;
    type SerializeSeq = Seq<'a>;
    type SerializeTuple = Seq<'a>;
    type SerializeTupleStruct = Seq<'a>;
    type SerializeTupleVariant = Seq<'a>;
    type SerializeMap = Seq<'a>;
    type SerializeStruct = &'a mut Walker;
    type SerializeStructVariant = &'a mut Walker;

    ignore!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_i128(i128),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_u128(u128),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
    );

    fn serialize_f32(self, value: f32) -> Result<(), Stop> {
        self.float(f64::from(value))
    }
    fn serialize_f64(self, value: f64) -> Result<(), Stop> {
        self.float(value)
    }
    fn serialize_none(self) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), Stop> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<(), Stop> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<(), Stop> {
        self.visit(Step::Field(variant), value)
    }
    fn serialize_seq(self, _len: Option<usize>) -> Result<Seq<'a>, Stop> {
        Ok(Seq::new(self))
    }
    fn serialize_tuple(self, _len: usize) -> Result<Seq<'a>, Stop> {
        Ok(Seq::new(self))
    }
    fn serialize_tuple_struct(self, _name: &'static str, _len: usize) -> Result<Seq<'a>, Stop> {
        Ok(Seq::new(self))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _len: usize,
    ) -> Result<Seq<'a>, Stop> {
        Ok(Seq::new(self))
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Seq<'a>, Stop> {
        Ok(Seq::new(self))
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Self, Stop> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _len: usize,
    ) -> Result<Self, Stop> {
        Ok(self)
    }
}

/// Sequences, tuples and maps: elements are named by their position (a map's keys and values
/// share one count, which is enough to find the value in a dump).
struct Seq<'a> {
    walker: &'a mut Walker,
    index: usize,
}

impl<'a> Seq<'a> {
    fn new(walker: &'a mut Walker) -> Self {
        Seq { walker, index: 0 }
    }

    fn element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        let index = self.index;
        self.index += 1;
        self.walker.visit(Step::Index(index), value)
    }
}

macro_rules! seq_like {
    ($($trait:ident :: $method:ident),* $(,)?) => {
        $(impl ser::$trait for Seq<'_> {
            type Ok = ();
            type Error = Stop;
            fn $method<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
                self.element(value)
            }
            fn end(self) -> Result<(), Stop> {
                Ok(())
            }
        })*
    };
}

seq_like!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field,
);

impl ser::SerializeMap for Seq<'_> {
    type Ok = ();
    type Error = Stop;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), Stop> {
        self.element(key)
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        self.element(value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

macro_rules! struct_like {
    ($($trait:ident),*) => {
        $(impl ser::$trait for &mut Walker {
            type Ok = ();
            type Error = Stop;
            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                name: &'static str,
                value: &T,
            ) -> Result<(), Stop> {
                self.visit(Step::Field(name), value)
            }
            fn end(self) -> Result<(), Stop> {
                Ok(())
            }
        })*
    };
}

struct_like!(SerializeStruct, SerializeStructVariant);

#[cfg(test)]
mod tests {
    use super::first_non_finite;
    use crate::{Blob, Features, Header, Image, PolicyAction};

    #[test]
    fn finds_the_first_non_finite_float_by_its_path() {
        let mut action = PolicyAction {
            action: vec![0.0, 1.0, f32::NAN],
            ..PolicyAction::default()
        };
        assert_eq!(first_non_finite(&action).as_deref(), Some("action[2]"));
        action.action[2] = 0.5;
        assert_eq!(first_non_finite(&action), None);
        action.uncertainty = Some(f32::INFINITY);
        assert_eq!(first_non_finite(&action).as_deref(), Some("uncertainty"));
    }

    #[test]
    fn finite_messages_and_pixels_pass() {
        let features = Features {
            header: Header::default(),
            values: vec![1e30, -1e-40, 0.0],
            ..Features::default()
        };
        assert_eq!(first_non_finite(&features), None);
        let image = Image {
            data: Blob::from(vec![0xff_u8; 1 << 16]),
            ..Image::default()
        };
        assert_eq!(first_non_finite(&image), None);
    }
}
