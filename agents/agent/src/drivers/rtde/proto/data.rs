//! RTDE's data types, values, recipes and data packages (the guide's field types table).

use std::fmt;

use super::{IN_USE, NOT_FOUND, PacketType, ProtoError, begin, finish};

/// RTDE's field types, as the guide names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DataType {
    /// `BOOL`: one byte, 0 or 1.
    Bool,
    /// `UINT8`.
    Uint8,
    /// `UINT32`.
    Uint32,
    /// `UINT64`.
    Uint64,
    /// `INT32`.
    Int32,
    /// `DOUBLE`: IEEE 754 binary64.
    Double,
    /// `VECTOR3D`: 3 doubles.
    Vector3d,
    /// `VECTOR6D`: 6 doubles.
    Vector6d,
    /// `VECTOR6INT32`: 6 int32.
    Vector6Int32,
    /// `VECTOR6UINT32`: 6 uint32.
    Vector6Uint32,
}

impl DataType {
    /// Every type.
    pub const ALL: [DataType; 10] = [
        DataType::Bool,
        DataType::Uint8,
        DataType::Uint32,
        DataType::Uint64,
        DataType::Int32,
        DataType::Double,
        DataType::Vector3d,
        DataType::Vector6d,
        DataType::Vector6Int32,
        DataType::Vector6Uint32,
    ];

    /// The name on the wire.
    pub fn name(self) -> &'static str {
        match self {
            DataType::Bool => "BOOL",
            DataType::Uint8 => "UINT8",
            DataType::Uint32 => "UINT32",
            DataType::Uint64 => "UINT64",
            DataType::Int32 => "INT32",
            DataType::Double => "DOUBLE",
            DataType::Vector3d => "VECTOR3D",
            DataType::Vector6d => "VECTOR6D",
            DataType::Vector6Int32 => "VECTOR6INT32",
            DataType::Vector6Uint32 => "VECTOR6UINT32",
        }
    }

    /// The type of a wire name.
    pub fn from_name(name: &str) -> Option<DataType> {
        DataType::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Bytes on the wire.
    pub fn size(self) -> usize {
        match self {
            DataType::Bool | DataType::Uint8 => 1,
            DataType::Uint32 | DataType::Int32 => 4,
            DataType::Uint64 | DataType::Double => 8,
            DataType::Vector3d => 24,
            DataType::Vector6d => 48,
            DataType::Vector6Int32 | DataType::Vector6Uint32 => 24,
        }
    }

    /// The type's zero value.
    pub fn zero(self) -> Value {
        match self {
            DataType::Bool => Value::Bool(false),
            DataType::Uint8 => Value::Uint8(0),
            DataType::Uint32 => Value::Uint32(0),
            DataType::Uint64 => Value::Uint64(0),
            DataType::Int32 => Value::Int32(0),
            DataType::Double => Value::Double(0.0),
            DataType::Vector3d => Value::Vector3d([0.0; 3]),
            DataType::Vector6d => Value::Vector6d([0.0; 6]),
            DataType::Vector6Int32 => Value::Vector6Int32([0; 6]),
            DataType::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
        }
    }
}

impl fmt::Display for DataType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One field's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// `BOOL`.
    Bool(bool),
    /// `UINT8`.
    Uint8(u8),
    /// `UINT32`.
    Uint32(u32),
    /// `UINT64`.
    Uint64(u64),
    /// `INT32`.
    Int32(i32),
    /// `DOUBLE`.
    Double(f64),
    /// `VECTOR3D`.
    Vector3d([f64; 3]),
    /// `VECTOR6D`.
    Vector6d([f64; 6]),
    /// `VECTOR6INT32`.
    Vector6Int32([i32; 6]),
    /// `VECTOR6UINT32`.
    Vector6Uint32([u32; 6]),
}

impl Value {
    /// Its type.
    pub fn data_type(&self) -> DataType {
        match self {
            Value::Bool(_) => DataType::Bool,
            Value::Uint8(_) => DataType::Uint8,
            Value::Uint32(_) => DataType::Uint32,
            Value::Uint64(_) => DataType::Uint64,
            Value::Int32(_) => DataType::Int32,
            Value::Double(_) => DataType::Double,
            Value::Vector3d(_) => DataType::Vector3d,
            Value::Vector6d(_) => DataType::Vector6d,
            Value::Vector6Int32(_) => DataType::Vector6Int32,
            Value::Vector6Uint32(_) => DataType::Vector6Uint32,
        }
    }

    /// Appends its wire bytes.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match self {
            Value::Bool(v) => out.push(u8::from(*v)),
            Value::Uint8(v) => out.push(*v),
            Value::Uint32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Uint64(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Int32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Double(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Vector3d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6d(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Int32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Uint32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
        }
    }

    /// Reads a value of type `t` from the front of `bytes` (at least `t.size()` long).
    fn decode(t: DataType, b: &[u8]) -> Value {
        let u32_at = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let u64_at = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[i..i + 8]);
            u64::from_be_bytes(a)
        };
        let f64_at = |i: usize| f64::from_bits(u64_at(i));
        match t {
            DataType::Bool => Value::Bool(b[0] != 0),
            DataType::Uint8 => Value::Uint8(b[0]),
            DataType::Uint32 => Value::Uint32(u32_at(0)),
            DataType::Uint64 => Value::Uint64(u64_at(0)),
            DataType::Int32 => Value::Int32(u32_at(0) as i32),
            DataType::Double => Value::Double(f64_at(0)),
            DataType::Vector3d => Value::Vector3d(std::array::from_fn(|k| f64_at(8 * k))),
            DataType::Vector6d => Value::Vector6d(std::array::from_fn(|k| f64_at(8 * k))),
            DataType::Vector6Int32 => {
                Value::Vector6Int32(std::array::from_fn(|k| u32_at(4 * k) as i32))
            }
            DataType::Vector6Uint32 => Value::Vector6Uint32(std::array::from_fn(|k| u32_at(4 * k))),
        }
    }

    /// The value as a double, for `DOUBLE`.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Double(v) => Some(*v),
            _ => None,
        }
    }

    /// The value as an integer, for the integer types.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Value::Bool(v) => Some(i64::from(*v)),
            Value::Uint8(v) => Some(i64::from(*v)),
            Value::Uint32(v) => Some(i64::from(*v)),
            Value::Int32(v) => Some(i64::from(*v)),
            Value::Uint64(v) => i64::try_from(*v).ok(),
            _ => None,
        }
    }

    /// The value as six doubles, for `VECTOR6D`.
    pub fn as_vector6d(&self) -> Option<&[f64; 6]> {
        match self {
            Value::Vector6d(v) => Some(v),
            _ => None,
        }
    }
}

/// A recipe: the fields of a data package, in order, and the id the controller gave it.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    /// The recipe id, the first byte of each of its data packages.
    pub id: u8,
    /// The fields: name and type.
    pub fields: Vec<(String, DataType)>,
}

impl Recipe {
    /// Payload bytes of one data package (recipe id included).
    pub fn package_len(&self) -> usize {
        1 + self.fields.iter().map(|(_, t)| t.size()).sum::<usize>()
    }

    /// The recipe from the names asked for and the controller's setup reply: `NOT_FOUND`,
    /// `IN_USE`, an unknown type name or a count other than the names' is an error.
    pub fn from_reply(names: &[&str], reply: &SetupReply) -> Result<Recipe, ProtoError> {
        if reply.types.len() != names.len() {
            return Err(ProtoError::FieldCount {
                asked: names.len(),
                got: reply.types.len(),
            });
        }
        let mut fields = Vec::with_capacity(names.len());
        for (name, ty) in names.iter().zip(&reply.types) {
            let t = match ty.as_str() {
                NOT_FOUND => {
                    return Err(ProtoError::NotFound {
                        name: name.to_string(),
                    });
                }
                IN_USE => {
                    return Err(ProtoError::InUse {
                        name: name.to_string(),
                    });
                }
                other => DataType::from_name(other)
                    .ok_or_else(|| ProtoError::UnknownDataType(other.to_string()))?,
            };
            fields.push((name.to_string(), t));
        }
        Ok(Recipe {
            id: reply.recipe_id,
            fields,
        })
    }

    /// Appends the whole data package packet (header, recipe id, `values` in the recipe's
    /// order) to `out`.
    pub fn encode_package(&self, values: &[Value], out: &mut Vec<u8>) -> Result<(), ProtoError> {
        if values.len() != self.fields.len() {
            return Err(ProtoError::FieldCount {
                asked: self.fields.len(),
                got: values.len(),
            });
        }
        let start = begin(out, PacketType::DataPackage);
        out.push(self.id);
        for (index, (v, (_, t))) in values.iter().zip(&self.fields).enumerate() {
            if v.data_type() != *t {
                out.truncate(start);
                return Err(ProtoError::WrongValue {
                    index,
                    expected: t.name(),
                });
            }
            v.encode(out);
        }
        finish(out, start)
    }

    /// Decodes a data package payload (recipe id first) into `values`, in the recipe's order.
    pub fn decode_package(
        &self,
        payload: &[u8],
        values: &mut Vec<Value>,
    ) -> Result<(), ProtoError> {
        let need = self.package_len();
        let Some(&id) = payload.first() else {
            return Err(ProtoError::Short {
                what: "data package",
                need,
                got: 0,
            });
        };
        if id != self.id {
            return Err(ProtoError::WrongRecipe {
                expected: self.id,
                got: id,
            });
        }
        if payload.len() < need {
            return Err(ProtoError::Short {
                what: "data package",
                need,
                got: payload.len(),
            });
        }
        if payload.len() > need {
            return Err(ProtoError::Trailing {
                what: "data package",
                extra: payload.len() - need,
            });
        }
        values.clear();
        let mut at = 1;
        for (_, t) in &self.fields {
            values.push(Value::decode(*t, &payload[at..]));
            at += t.size();
        }
        Ok(())
    }
}

/// A setup reply: the recipe id and one type name per variable asked for (`NOT_FOUND`,
/// `IN_USE` included).
#[derive(Debug, Clone, PartialEq)]
pub struct SetupReply {
    /// The recipe id (0: the recipe is not usable).
    pub recipe_id: u8,
    /// The type names, in the order asked.
    pub types: Vec<String>,
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::super::{HEADER, split};
    use super::*;

    fn recipe() -> Recipe {
        Recipe {
            id: 3,
            fields: vec![
                ("timestamp".into(), DataType::Double),
                ("actual_q".into(), DataType::Vector6d),
                ("robot_mode".into(), DataType::Int32),
                ("runtime_state".into(), DataType::Uint32),
                ("flag".into(), DataType::Bool),
                ("joint_mode".into(), DataType::Vector6Int32),
                ("bits".into(), DataType::Uint64),
                ("tool".into(), DataType::Vector3d),
                ("b".into(), DataType::Uint8),
                ("u6".into(), DataType::Vector6Uint32),
            ],
        }
    }

    #[test]
    fn a_data_package_round_trips_against_its_recipe() {
        let r = recipe();
        let values = vec![
            Value::Double(12.5),
            Value::Vector6d([0.1, -0.2, 0.3, -0.4, 0.5, -0.6]),
            Value::Int32(-1),
            Value::Uint32(2),
            Value::Bool(true),
            Value::Vector6Int32([253, -1, 0, 1, 2, 3]),
            Value::Uint64(u64::MAX - 1),
            Value::Vector3d([1.0, 2.0, 3.0]),
            Value::Uint8(200),
            Value::Vector6Uint32([1, 2, 3, 4, 5, u32::MAX]),
        ];
        let mut out = Vec::new();
        r.encode_package(&values, &mut out).unwrap();
        assert_eq!(out.len(), HEADER + r.package_len());
        assert_eq!(&out[3..5], &[3, 0x40]); // recipe id, then 12.5's first byte
        let (t, payload) = split(&out).unwrap();
        assert_eq!(t, PacketType::DataPackage);
        let mut back = Vec::new();
        r.decode_package(payload, &mut back).unwrap();
        assert_eq!(back, values);
        // The wrong recipe, a short package, a wrongly typed value.
        let mut other = payload.to_vec();
        other[0] = 4;
        assert_eq!(
            r.decode_package(&other, &mut back),
            Err(ProtoError::WrongRecipe {
                expected: 3,
                got: 4
            })
        );
        assert!(matches!(
            r.decode_package(&payload[..20], &mut back),
            Err(ProtoError::Short { .. })
        ));
        let mut bad = values.clone();
        bad[2] = Value::Double(1.0);
        assert_eq!(
            r.encode_package(&bad, &mut out),
            Err(ProtoError::WrongValue {
                index: 2,
                expected: "INT32"
            })
        );
    }

    #[test]
    fn a_not_found_or_in_use_variable_is_named() {
        let reply = SetupReply {
            recipe_id: 0,
            types: vec!["DOUBLE".into(), "NOT_FOUND".into()],
        };
        assert_eq!(
            Recipe::from_reply(&["timestamp", "actual_qq"], &reply),
            Err(ProtoError::NotFound {
                name: "actual_qq".into()
            })
        );
        let reply = SetupReply {
            recipe_id: 0,
            types: vec!["IN_USE".into()],
        };
        assert_eq!(
            Recipe::from_reply(&["input_int_register_24"], &reply),
            Err(ProtoError::InUse {
                name: "input_int_register_24".into()
            })
        );
        let ok = SetupReply {
            recipe_id: 1,
            types: vec!["DOUBLE".into(), "VECTOR6D".into()],
        };
        let r = Recipe::from_reply(&["timestamp", "actual_q"], &ok).unwrap();
        assert_eq!(r.id, 1);
        assert_eq!(r.package_len(), 1 + 8 + 48);
    }
}
