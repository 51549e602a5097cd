//! A minimal serde serializer that flattens a struct of scalar fields into `(name, value)`
//! pairs with the exact values (f64 bits untouched, u64 kept whole): the one reflection of
//! [`super::ModelParams`] ([`super::ModelParams::fields`]), from which the job identity,
//! the content hashes and the typed HDF5 attributes are built. The TOML and JSON value
//! serializers cannot serve here: TOML discards the sign of NaN and has no u64, JSON has
//! no NaN.

use serde::Serialize;
use serde::ser::{self, Impossible};

/// One scalar field value.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Scalar {
    /// A float, bit-exact.
    F64(f64),
    /// A signed integer.
    I64(i64),
    /// An unsigned integer.
    U64(u64),
    /// A boolean.
    Bool(bool),
    /// A string (also unit enum variants, by name).
    Str(String),
}

/// Why a value could not be flattened.
#[derive(Debug)]
pub(crate) struct FlatError(String);

impl std::fmt::Display for FlatError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FlatError {}

impl ser::Error for FlatError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        FlatError(msg.to_string())
    }
}

fn unsupported<T>(what: &str) -> Result<T, FlatError> {
    Err(FlatError(format!(
        "{what} is not supported (only a struct of scalar fields)"
    )))
}

/// The fields of a struct of scalars, in declaration order (`None` fields omitted).
pub(crate) fn flatten<T: Serialize>(x: &T) -> Result<Vec<(String, Scalar)>, FlatError> {
    let mut out = Vec::new();
    x.serialize(StructSer { out: &mut out })?;
    Ok(out)
}

struct StructSer<'a> {
    out: &'a mut Vec<(String, Scalar)>,
}

impl ser::SerializeStruct for StructSer<'_> {
    type Ok = ();
    type Error = FlatError;

    fn serialize_field<T: ?Sized + Serialize>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), FlatError> {
        if let Some(v) = value
            .serialize(ScalarSer)
            .map_err(|e| FlatError(format!("field `{key}`: {e}")))?
        {
            self.out.push((key.to_owned(), v));
        }
        Ok(())
    }

    fn end(self) -> Result<(), FlatError> {
        Ok(())
    }
}

/// The compound forms (sequences, tuples, maps, enums with data), which neither a struct of
/// scalars nor one of its fields may take.
macro_rules! compounds_unsupported {
    () => {
        fn serialize_newtype_variant<T: ?Sized + Serialize>(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: &T,
        ) -> Result<Self::Ok, FlatError> {
            unsupported("an enum with data")
        }
        fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, FlatError> {
            unsupported("a sequence")
        }
        fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, FlatError> {
            unsupported("a tuple")
        }
        fn serialize_tuple_struct(
            self,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleStruct, FlatError> {
            unsupported("a tuple struct")
        }
        fn serialize_tuple_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeTupleVariant, FlatError> {
            unsupported("an enum with data")
        }
        fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, FlatError> {
            unsupported("a map")
        }
        fn serialize_struct_variant(
            self,
            _: &'static str,
            _: u32,
            _: &'static str,
            _: usize,
        ) -> Result<Self::SerializeStructVariant, FlatError> {
            unsupported("an enum with data")
        }
    };
}

macro_rules! top_unsupported {
    ($($f:ident($($t:ty),*)),* $(,)?) => {
        $(fn $f(self, $(_: $t),*) -> Result<(), FlatError> {
            unsupported("a top-level value that is not a struct")
        })*
    };
}

impl<'a> ser::Serializer for StructSer<'a> {
    type Ok = ();
    type Error = FlatError;
    type SerializeSeq = Impossible<(), FlatError>;
    type SerializeTuple = Impossible<(), FlatError>;
    type SerializeTupleStruct = Impossible<(), FlatError>;
    type SerializeTupleVariant = Impossible<(), FlatError>;
    type SerializeMap = Impossible<(), FlatError>;
    type SerializeStruct = StructSer<'a>;
    type SerializeStructVariant = Impossible<(), FlatError>;

    fn serialize_struct(self, _: &'static str, _: usize) -> Result<StructSer<'a>, FlatError> {
        Ok(self)
    }

    top_unsupported!(
        serialize_bool(bool),
        serialize_i8(i8),
        serialize_i16(i16),
        serialize_i32(i32),
        serialize_i64(i64),
        serialize_u8(u8),
        serialize_u16(u16),
        serialize_u32(u32),
        serialize_u64(u64),
        serialize_f32(f32),
        serialize_f64(f64),
        serialize_char(char),
        serialize_str(&str),
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str),
    );

    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), FlatError> {
        unsupported("a top-level option")
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<(), FlatError> {
        unsupported("a newtype struct")
    }
    compounds_unsupported!();
}

/// `fn serialize_x(self, v: T) -> R` giving `Scalar::Form(v.into())`, for each `x(T) => Form`.
macro_rules! scalar_as {
    ($($f:ident($t:ty) => $form:ident),* $(,)?) => {
        $(fn $f(self, v: $t) -> R {
            Ok(Some(Scalar::$form(v.into())))
        })*
    };
}

/// Serializes one field value; `None` for an absent option.
struct ScalarSer;

type R = Result<Option<Scalar>, FlatError>;

impl ser::Serializer for ScalarSer {
    type Ok = Option<Scalar>;
    type Error = FlatError;
    type SerializeSeq = Impossible<Option<Scalar>, FlatError>;
    type SerializeTuple = Impossible<Option<Scalar>, FlatError>;
    type SerializeTupleStruct = Impossible<Option<Scalar>, FlatError>;
    type SerializeTupleVariant = Impossible<Option<Scalar>, FlatError>;
    type SerializeMap = Impossible<Option<Scalar>, FlatError>;
    type SerializeStruct = Impossible<Option<Scalar>, FlatError>;
    type SerializeStructVariant = Impossible<Option<Scalar>, FlatError>;

    // Narrow numbers widen into the three exact forms.
    scalar_as!(
        serialize_bool(bool) => Bool,
        serialize_i8(i8) => I64,
        serialize_i16(i16) => I64,
        serialize_i32(i32) => I64,
        serialize_i64(i64) => I64,
        serialize_u8(u8) => U64,
        serialize_u16(u16) => U64,
        serialize_u32(u32) => U64,
        serialize_u64(u64) => U64,
        serialize_f32(f32) => F64,
        serialize_f64(f64) => F64,
    );
    fn serialize_char(self, v: char) -> R {
        Ok(Some(Scalar::Str(v.to_string())))
    }
    fn serialize_str(self, v: &str) -> R {
        Ok(Some(Scalar::Str(v.to_owned())))
    }
    fn serialize_bytes(self, _: &[u8]) -> R {
        unsupported("bytes")
    }
    fn serialize_none(self) -> R {
        Ok(None)
    }
    fn serialize_some<T: ?Sized + Serialize>(self, v: &T) -> R {
        v.serialize(ScalarSer)
    }
    fn serialize_unit(self) -> R {
        unsupported("a unit value")
    }
    fn serialize_unit_struct(self, _: &'static str) -> R {
        unsupported("a unit struct")
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, variant: &'static str) -> R {
        Ok(Some(Scalar::Str(variant.to_owned())))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, v: &T) -> R {
        v.serialize(ScalarSer)
    }
    compounds_unsupported!();
    fn serialize_struct(
        self,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStruct, FlatError> {
        unsupported("a nested struct")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct S {
        a: f64,
        b: u64,
        c: Option<i32>,
        d: Option<f64>,
        e: bool,
        f: String,
    }

    #[test]
    fn keeps_exact_values_and_skips_none() {
        let nan = f64::from_bits(0xfff0_0000_0000_0001);
        let v = flatten(&S {
            a: nan,
            b: u64::MAX,
            c: None,
            d: Some(-0.0),
            e: true,
            f: "x".into(),
        })
        .unwrap();
        let names: Vec<&str> = v.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(names, ["a", "b", "d", "e", "f"]);
        let Scalar::F64(a) = v[0].1 else { panic!() };
        assert_eq!(a.to_bits(), nan.to_bits());
        assert_eq!(v[1].1, Scalar::U64(u64::MAX));
        let Scalar::F64(d) = v[2].1 else { panic!() };
        assert_eq!(d.to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn refuses_non_structs() {
        assert!(flatten(&3.0).is_err());
        assert!(flatten(&vec![1]).is_err());
    }
}
