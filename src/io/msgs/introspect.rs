//! Test-only serde serializer that records the shape of a value: struct names, field names
//! in order, primitive kinds, fixed array lengths and sequence element shapes. Used to prove
//! that each Rust struct matches its `.msg` definition.

use serde::ser::{self, Serialize};

/// Shape of a serialized value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Shape {
    Bool,
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
    Str,
    /// Fixed array (serde tuple) of `n` elements of one shape.
    Array(usize, Box<Shape>),
    /// Sequence; element shape of the first element, `None` if empty.
    Seq(Option<Box<Shape>>),
    /// Struct with its name and ordered fields.
    Struct(String, Vec<(String, Shape)>),
}

#[derive(Debug)]
pub(crate) struct Unsupported(String);

impl std::fmt::Display for Unsupported {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for Unsupported {}
impl ser::Error for Unsupported {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

/// Records the shape of `value`.
pub(crate) fn shape_of<T: Serialize>(value: &T) -> Result<Shape, Unsupported> {
    value.serialize(ShapeSer)
}

pub(crate) struct ShapeSer;

pub(crate) struct Collect {
    kind: CollectKind,
    items: Vec<Shape>,
    fields: Vec<(String, Shape)>,
}

enum CollectKind {
    Seq,
    Tuple(usize),
    Struct(String),
}

fn unsupported<T>(what: &str) -> Result<T, Unsupported> {
    Err(Unsupported(format!("{what} is not used by ROS messages")))
}

impl ser::Serializer for ShapeSer {
    type Ok = Shape;
    type Error = Unsupported;
    type SerializeSeq = Collect;
    type SerializeTuple = Collect;
    type SerializeTupleStruct = Collect;
    type SerializeTupleVariant = ser::Impossible<Shape, Unsupported>;
    type SerializeMap = ser::Impossible<Shape, Unsupported>;
    type SerializeStruct = Collect;
    type SerializeStructVariant = ser::Impossible<Shape, Unsupported>;

    fn serialize_bool(self, _: bool) -> Result<Shape, Unsupported> {
        Ok(Shape::Bool)
    }
    fn serialize_i8(self, _: i8) -> Result<Shape, Unsupported> {
        Ok(Shape::I8)
    }
    fn serialize_i16(self, _: i16) -> Result<Shape, Unsupported> {
        Ok(Shape::I16)
    }
    fn serialize_i32(self, _: i32) -> Result<Shape, Unsupported> {
        Ok(Shape::I32)
    }
    fn serialize_i64(self, _: i64) -> Result<Shape, Unsupported> {
        Ok(Shape::I64)
    }
    fn serialize_u8(self, _: u8) -> Result<Shape, Unsupported> {
        Ok(Shape::U8)
    }
    fn serialize_u16(self, _: u16) -> Result<Shape, Unsupported> {
        Ok(Shape::U16)
    }
    fn serialize_u32(self, _: u32) -> Result<Shape, Unsupported> {
        Ok(Shape::U32)
    }
    fn serialize_u64(self, _: u64) -> Result<Shape, Unsupported> {
        Ok(Shape::U64)
    }
    fn serialize_f32(self, _: f32) -> Result<Shape, Unsupported> {
        Ok(Shape::F32)
    }
    fn serialize_f64(self, _: f64) -> Result<Shape, Unsupported> {
        Ok(Shape::F64)
    }
    fn serialize_char(self, _: char) -> Result<Shape, Unsupported> {
        unsupported("char")
    }
    fn serialize_str(self, _: &str) -> Result<Shape, Unsupported> {
        Ok(Shape::Str)
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<Shape, Unsupported> {
        unsupported("bytes")
    }
    fn serialize_none(self) -> Result<Shape, Unsupported> {
        unsupported("Option")
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Shape, Unsupported> {
        unsupported("Option")
    }
    fn serialize_unit(self) -> Result<Shape, Unsupported> {
        unsupported("unit")
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<Shape, Unsupported> {
        unsupported("unit struct")
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<Shape, Unsupported> {
        unsupported("enum")
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        value: &T,
    ) -> Result<Shape, Unsupported> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Shape, Unsupported> {
        unsupported("enum")
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Collect, Unsupported> {
        Ok(Collect {
            kind: CollectKind::Seq,
            items: Vec::new(),
            fields: Vec::new(),
        })
    }
    fn serialize_tuple(self, len: usize) -> Result<Collect, Unsupported> {
        Ok(Collect {
            kind: CollectKind::Tuple(len),
            items: Vec::new(),
            fields: Vec::new(),
        })
    }
    fn serialize_tuple_struct(self, _: &'static str, len: usize) -> Result<Collect, Unsupported> {
        self.serialize_tuple(len)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, Unsupported> {
        unsupported("enum")
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Unsupported> {
        unsupported("map")
    }
    fn serialize_struct(self, name: &'static str, _: usize) -> Result<Collect, Unsupported> {
        Ok(Collect {
            kind: CollectKind::Struct(name.to_string()),
            items: Vec::new(),
            fields: Vec::new(),
        })
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, Unsupported> {
        unsupported("enum")
    }
}

impl Collect {
    fn finish(self) -> Result<Shape, Unsupported> {
        match self.kind {
            CollectKind::Seq => Ok(Shape::Seq(self.items.into_iter().next().map(Box::new))),
            CollectKind::Tuple(n) => {
                let first = self
                    .items
                    .first()
                    .cloned()
                    .ok_or_else(|| Unsupported("empty fixed array".into()))?;
                if self.items.iter().any(|s| *s != first) || self.items.len() != n {
                    return unsupported("heterogeneous tuple");
                }
                Ok(Shape::Array(n, Box::new(first)))
            }
            CollectKind::Struct(name) => Ok(Shape::Struct(name, self.fields)),
        }
    }
}

/// Sequences, tuples and tuple structs collect their elements the same way.
macro_rules! collect_elements {
    ($($trait:ident :: $method:ident),+) => {$(
        impl ser::$trait for Collect {
            type Ok = Shape;
            type Error = Unsupported;
            fn $method<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), Unsupported> {
                self.items.push(value.serialize(ShapeSer)?);
                Ok(())
            }
            fn end(self) -> Result<Shape, Unsupported> {
                self.finish()
            }
        }
    )+};
}
collect_elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field
);

impl ser::SerializeStruct for Collect {
    type Ok = Shape;
    type Error = Unsupported;
    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), Unsupported> {
        self.fields
            .push((key.to_string(), value.serialize(ShapeSer)?));
        Ok(())
    }
    fn end(self) -> Result<Shape, Unsupported> {
        self.finish()
    }
}
