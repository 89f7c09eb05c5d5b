//! The RTDE wire format, both directions, without sockets.
//!
//! Source: Universal Robots, "Real-Time Data Exchange (RTDE) Guide" (support article 22229,
//! <https://docs.universal-robots.com/tutorials/communication-protocol-tutorials/rtde-guide.html>),
//! cross-checked against UR's reference client (`UniversalRobots/RTDE_Python_Client_Library`,
//! `rtde/rtde.py` and `rtde/serialize.py`). Protocol version 2.
//!
//! Every packet is `uint16 size` (the whole packet, the 3-byte header included), `uint8 type`,
//! then the payload; all numbers big-endian. The payloads:
//!
//! | type | client → controller | controller → client |
//! |---|---|---|
//! | `V` 86 request protocol version | `uint16 version` | `uint8 accepted` |
//! | `v` 118 get URControl version | — | `uint32 major, minor, bugfix, build` |
//! | `M` 77 text message | `uint8 len, message, uint8 len, source, uint8 level` | the same |
//! | `O` 79 setup outputs | `double frequency`, names joined by `,` | `uint8 recipe id`, types joined by `,` |
//! | `I` 73 setup inputs | names joined by `,` | `uint8 recipe id`, types joined by `,` |
//! | `S` 83 start | — | `uint8 accepted` |
//! | `P` 80 pause | — | `uint8 accepted` |
//! | `U` 85 data package | `uint8 recipe id`, the inputs | `uint8 recipe id`, the outputs |
//!
//! A setup reply names `NOT_FOUND` for a variable the controller does not have and `IN_USE`
//! for an input another client or fieldbus already writes; such a recipe is not usable (the
//! controller answers recipe id 0).

use std::fmt;

mod data;
mod stream;

pub use data::{DataType, Recipe, SetupReply, Value};
pub use stream::StreamDecoder;

/// Bytes of a packet header: `uint16 size`, `uint8 type`.
pub const HEADER: usize = 3;

/// The protocol version armada speaks.
pub const PROTOCOL_VERSION: u16 = 2;

/// The type name a setup reply gives a variable the controller does not have.
pub const NOT_FOUND: &str = "NOT_FOUND";
/// The type name a setup reply gives an input another client already writes.
pub const IN_USE: &str = "IN_USE";

/// What is wrong with bytes that should be an RTDE packet.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProtoError {
    /// Fewer bytes than the field being read needs.
    #[error("{what}: needs {need} bytes, has {got}")]
    Short {
        /// The field or packet being read.
        what: &'static str,
        /// Bytes it needs.
        need: usize,
        /// Bytes there are.
        got: usize,
    },
    /// Bytes left over after the last field.
    #[error("{what}: {extra} bytes after the last field")]
    Trailing {
        /// The packet being read.
        what: &'static str,
        /// Bytes left over.
        extra: usize,
    },
    /// A packet type byte RTDE does not define.
    #[error("unknown packet type {0} ({0:#04x})")]
    UnknownType(u8),
    /// A header whose size is not the packet's length.
    #[error("header says {declared} bytes, packet has {actual}")]
    SizeMismatch {
        /// The header's `size`.
        declared: usize,
        /// The bytes given.
        actual: usize,
    },
    /// A header size below the header itself.
    #[error("header size {0} is smaller than the 3-byte header")]
    TooSmall(usize),
    /// A header size above the receiver's limit.
    #[error("packet of {size} bytes is larger than the {max}-byte limit")]
    TooLarge {
        /// The header's `size`.
        size: usize,
        /// The limit.
        max: usize,
    },
    /// A type name the guide does not list.
    #[error("unknown data type `{0}`")]
    UnknownDataType(String),
    /// The controller does not have this variable.
    #[error("variable `{name}` is NOT_FOUND")]
    NotFound {
        /// The variable's name.
        name: String,
    },
    /// Another client already writes this input.
    #[error("input `{name}` is IN_USE")]
    InUse {
        /// The variable's name.
        name: String,
    },
    /// A setup reply with a different number of types than variables asked for.
    #[error("asked for {asked} variables, the reply has {got} types")]
    FieldCount {
        /// Variables asked for.
        asked: usize,
        /// Types in the reply.
        got: usize,
    },
    /// A data package for a recipe other than the expected one.
    #[error("data package for recipe {got}, expected {expected}")]
    WrongRecipe {
        /// The recipe id expected.
        expected: u8,
        /// The recipe id in the package.
        got: u8,
    },
    /// A value of another type than the recipe's field.
    #[error("field {index} of the recipe is {expected}, the value is not")]
    WrongValue {
        /// 0-based field index.
        index: usize,
        /// The field's type name.
        expected: &'static str,
    },
    /// Text that is not UTF-8, or longer than its one-byte length allows.
    #[error("{what} is not UTF-8 text of at most 255 bytes")]
    BadText {
        /// The field.
        what: &'static str,
    },
}

/// RTDE's packet types (the header's `type` byte, an ASCII letter).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum PacketType {
    /// `RTDE_REQUEST_PROTOCOL_VERSION`, `V`.
    RequestProtocolVersion = b'V',
    /// `RTDE_GET_URCONTROL_VERSION`, `v`.
    GetUrcontrolVersion = b'v',
    /// `RTDE_TEXT_MESSAGE`, `M`.
    TextMessage = b'M',
    /// `RTDE_DATA_PACKAGE`, `U`.
    DataPackage = b'U',
    /// `RTDE_CONTROL_PACKAGE_SETUP_OUTPUTS`, `O`.
    SetupOutputs = b'O',
    /// `RTDE_CONTROL_PACKAGE_SETUP_INPUTS`, `I`.
    SetupInputs = b'I',
    /// `RTDE_CONTROL_PACKAGE_START`, `S`.
    Start = b'S',
    /// `RTDE_CONTROL_PACKAGE_PAUSE`, `P`.
    Pause = b'P',
}

impl PacketType {
    /// The type for a header byte.
    pub fn from_byte(b: u8) -> Result<PacketType, ProtoError> {
        Ok(match b {
            b'V' => PacketType::RequestProtocolVersion,
            b'v' => PacketType::GetUrcontrolVersion,
            b'M' => PacketType::TextMessage,
            b'U' => PacketType::DataPackage,
            b'O' => PacketType::SetupOutputs,
            b'I' => PacketType::SetupInputs,
            b'S' => PacketType::Start,
            b'P' => PacketType::Pause,
            other => return Err(ProtoError::UnknownType(other)),
        })
    }
}

/// The controller's software version (`RTDE_GET_URCONTROL_VERSION`'s reply).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerVersion {
    /// 3 on CB3 controllers, 5 on e-Series (the guide's examples; ur_rtde takes > 3 as
    /// e-Series).
    pub major: u32,
    /// Minor version.
    pub minor: u32,
    /// Bug-fix version.
    pub bugfix: u32,
    /// Build number.
    pub build: u32,
}

impl ControllerVersion {
    /// The highest RTDE update rate this controller runs, Hz: 125 on CB3 (major ≤ 3), 500 on
    /// e-Series (the guide: "500 Hz on e-Series").
    pub fn max_frequency(&self) -> f64 {
        if self.major <= 3 { 125.0 } else { 500.0 }
    }
}

impl fmt::Display for ControllerVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}.{}.{}.{}",
            self.major, self.minor, self.bugfix, self.build
        )
    }
}

/// A text message's level (`RTDE_TEXT_MESSAGE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// 0, `EXCEPTION_MESSAGE`.
    Exception,
    /// 1, `ERROR_MESSAGE`.
    Error,
    /// 2, `WARNING_MESSAGE`.
    Warning,
    /// 3, `INFO_MESSAGE` (and any other value).
    Info,
}

impl Level {
    fn byte(self) -> u8 {
        match self {
            Level::Exception => 0,
            Level::Error => 1,
            Level::Warning => 2,
            Level::Info => 3,
        }
    }

    fn from_byte(b: u8) -> Level {
        match b {
            0 => Level::Exception,
            1 => Level::Error,
            2 => Level::Warning,
            _ => Level::Info,
        }
    }
}

/// A packet from the client to the controller. Data packages are not here: their payload
/// needs the recipe ([`Recipe::decode_package`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ClientPacket {
    /// `V`: the protocol version the client speaks.
    RequestProtocolVersion {
        /// Protocol version (armada: 2).
        version: u16,
    },
    /// `v`.
    GetUrcontrolVersion,
    /// `O`: the outputs the controller is to send, and how often.
    SetupOutputs {
        /// Update rate, Hz.
        frequency: f64,
        /// Variable names.
        names: Vec<String>,
    },
    /// `I`: the inputs the client will write.
    SetupInputs {
        /// Variable names.
        names: Vec<String>,
    },
    /// `S`.
    Start,
    /// `P`.
    Pause,
    /// `M`.
    TextMessage(Text),
    /// `U`: the payload, recipe id first.
    DataPackage(Vec<u8>),
}

/// A packet from the controller to the client.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerPacket {
    /// `V`: whether the requested protocol version is accepted.
    ProtocolVersion {
        /// Accepted.
        accepted: bool,
    },
    /// `v`.
    UrcontrolVersion(ControllerVersion),
    /// `O`.
    SetupOutputs(SetupReply),
    /// `I`.
    SetupInputs(SetupReply),
    /// `S`: whether synchronisation started.
    Start {
        /// Accepted.
        accepted: bool,
    },
    /// `P`: whether synchronisation paused.
    Pause {
        /// Accepted.
        accepted: bool,
    },
    /// `M`.
    TextMessage(Text),
    /// `U`: the payload, recipe id first.
    DataPackage(Vec<u8>),
}

/// A text message (protocol version 2 layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Text {
    /// The message.
    pub message: String,
    /// Who sent it.
    pub source: String,
    /// Its level.
    pub level: Level,
}

/// Starts a packet of `t` in `out`: returns where it begins, for [`finish`].
pub(super) fn begin(out: &mut Vec<u8>, t: PacketType) -> usize {
    let start = out.len();
    out.extend_from_slice(&[0, 0, t as u8]);
    start
}

/// Writes the size of the packet begun at `start` into its header.
pub(super) fn finish(out: &mut Vec<u8>, start: usize) -> Result<(), ProtoError> {
    let size = out.len() - start;
    let Ok(s) = u16::try_from(size) else {
        out.truncate(start);
        return Err(ProtoError::TooLarge {
            size,
            max: usize::from(u16::MAX),
        });
    };
    out[start..start + 2].copy_from_slice(&s.to_be_bytes());
    Ok(())
}

fn put_text(out: &mut Vec<u8>, s: &str, what: &'static str) -> Result<(), ProtoError> {
    let len = u8::try_from(s.len()).map_err(|_| ProtoError::BadText { what })?;
    out.push(len);
    out.extend_from_slice(s.as_bytes());
    Ok(())
}

fn encode_text(out: &mut Vec<u8>, t: &Text) -> Result<(), ProtoError> {
    put_text(out, &t.message, "text message")?;
    put_text(out, &t.source, "text message source")?;
    out.push(t.level.byte());
    Ok(())
}

impl ClientPacket {
    /// Appends the framed packet to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), ProtoError> {
        let start = out.len();
        let r = (|| {
            match self {
                ClientPacket::RequestProtocolVersion { version } => {
                    begin(out, PacketType::RequestProtocolVersion);
                    out.extend_from_slice(&version.to_be_bytes());
                }
                ClientPacket::GetUrcontrolVersion => {
                    begin(out, PacketType::GetUrcontrolVersion);
                }
                ClientPacket::SetupOutputs { frequency, names } => {
                    begin(out, PacketType::SetupOutputs);
                    out.extend_from_slice(&frequency.to_be_bytes());
                    out.extend_from_slice(names.join(",").as_bytes());
                }
                ClientPacket::SetupInputs { names } => {
                    begin(out, PacketType::SetupInputs);
                    out.extend_from_slice(names.join(",").as_bytes());
                }
                ClientPacket::Start => {
                    begin(out, PacketType::Start);
                }
                ClientPacket::Pause => {
                    begin(out, PacketType::Pause);
                }
                ClientPacket::TextMessage(t) => {
                    begin(out, PacketType::TextMessage);
                    encode_text(out, t)?;
                }
                ClientPacket::DataPackage(p) => {
                    begin(out, PacketType::DataPackage);
                    out.extend_from_slice(p);
                }
            }
            Ok(())
        })();
        match r {
            Ok(()) => finish(out, start),
            Err(e) => {
                out.truncate(start);
                Err(e)
            }
        }
    }

    /// Decodes one whole packet (header included), as the controller reads it.
    pub fn decode(packet: &[u8]) -> Result<ClientPacket, ProtoError> {
        let (t, p) = split(packet)?;
        Ok(match t {
            PacketType::RequestProtocolVersion => {
                exact(p, 2, "protocol version request")?;
                ClientPacket::RequestProtocolVersion {
                    version: u16::from_be_bytes([p[0], p[1]]),
                }
            }
            PacketType::GetUrcontrolVersion => {
                exact(p, 0, "URControl version request")?;
                ClientPacket::GetUrcontrolVersion
            }
            PacketType::SetupOutputs => {
                at_least(p, 8, "setup outputs")?;
                let mut f = [0u8; 8];
                f.copy_from_slice(&p[..8]);
                ClientPacket::SetupOutputs {
                    frequency: f64::from_be_bytes(f),
                    names: names(&p[8..], "setup outputs names")?,
                }
            }
            PacketType::SetupInputs => ClientPacket::SetupInputs {
                names: names(p, "setup inputs names")?,
            },
            PacketType::Start => {
                exact(p, 0, "start")?;
                ClientPacket::Start
            }
            PacketType::Pause => {
                exact(p, 0, "pause")?;
                ClientPacket::Pause
            }
            PacketType::TextMessage => ClientPacket::TextMessage(decode_text(p)?),
            PacketType::DataPackage => {
                at_least(p, 1, "data package")?;
                ClientPacket::DataPackage(p.to_vec())
            }
        })
    }
}

impl ControllerPacket {
    /// Appends the framed packet to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<(), ProtoError> {
        let start = out.len();
        let r = (|| {
            match self {
                ControllerPacket::ProtocolVersion { accepted } => {
                    begin(out, PacketType::RequestProtocolVersion);
                    out.push(u8::from(*accepted));
                }
                ControllerPacket::UrcontrolVersion(v) => {
                    begin(out, PacketType::GetUrcontrolVersion);
                    for x in [v.major, v.minor, v.bugfix, v.build] {
                        out.extend_from_slice(&x.to_be_bytes());
                    }
                }
                ControllerPacket::SetupOutputs(r) | ControllerPacket::SetupInputs(r) => {
                    let t = if matches!(self, ControllerPacket::SetupOutputs(_)) {
                        PacketType::SetupOutputs
                    } else {
                        PacketType::SetupInputs
                    };
                    begin(out, t);
                    out.push(r.recipe_id);
                    out.extend_from_slice(r.types.join(",").as_bytes());
                }
                ControllerPacket::Start { accepted } => {
                    begin(out, PacketType::Start);
                    out.push(u8::from(*accepted));
                }
                ControllerPacket::Pause { accepted } => {
                    begin(out, PacketType::Pause);
                    out.push(u8::from(*accepted));
                }
                ControllerPacket::TextMessage(t) => {
                    begin(out, PacketType::TextMessage);
                    encode_text(out, t)?;
                }
                ControllerPacket::DataPackage(p) => {
                    begin(out, PacketType::DataPackage);
                    out.extend_from_slice(p);
                }
            }
            Ok(())
        })();
        match r {
            Ok(()) => finish(out, start),
            Err(e) => {
                out.truncate(start);
                Err(e)
            }
        }
    }

    /// Decodes one whole packet (header included), as the client reads it.
    pub fn decode(packet: &[u8]) -> Result<ControllerPacket, ProtoError> {
        let (t, p) = split(packet)?;
        let flag = |p: &[u8], what| exact(p, 1, what).map(|()| p[0] != 0);
        Ok(match t {
            PacketType::RequestProtocolVersion => ControllerPacket::ProtocolVersion {
                accepted: flag(p, "protocol version reply")?,
            },
            PacketType::GetUrcontrolVersion => {
                exact(p, 16, "URControl version reply")?;
                let w = |i: usize| u32::from_be_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]]);
                ControllerPacket::UrcontrolVersion(ControllerVersion {
                    major: w(0),
                    minor: w(4),
                    bugfix: w(8),
                    build: w(12),
                })
            }
            PacketType::SetupOutputs | PacketType::SetupInputs => {
                at_least(p, 1, "setup reply")?;
                let reply = SetupReply {
                    recipe_id: p[0],
                    types: names(&p[1..], "setup reply types")?,
                };
                if t == PacketType::SetupOutputs {
                    ControllerPacket::SetupOutputs(reply)
                } else {
                    ControllerPacket::SetupInputs(reply)
                }
            }
            PacketType::Start => ControllerPacket::Start {
                accepted: flag(p, "start reply")?,
            },
            PacketType::Pause => ControllerPacket::Pause {
                accepted: flag(p, "pause reply")?,
            },
            PacketType::TextMessage => ControllerPacket::TextMessage(decode_text(p)?),
            PacketType::DataPackage => {
                at_least(p, 1, "data package")?;
                ControllerPacket::DataPackage(p.to_vec())
            }
        })
    }
}

/// Checks the header of a whole packet and returns its type and payload.
pub fn split(packet: &[u8]) -> Result<(PacketType, &[u8]), ProtoError> {
    at_least(packet, HEADER, "packet header")?;
    let size = usize::from(u16::from_be_bytes([packet[0], packet[1]]));
    if size != packet.len() {
        return Err(ProtoError::SizeMismatch {
            declared: size,
            actual: packet.len(),
        });
    }
    Ok((PacketType::from_byte(packet[2])?, &packet[HEADER..]))
}

fn exact(p: &[u8], n: usize, what: &'static str) -> Result<(), ProtoError> {
    at_least(p, n, what)?;
    if p.len() > n {
        return Err(ProtoError::Trailing {
            what,
            extra: p.len() - n,
        });
    }
    Ok(())
}

fn at_least(p: &[u8], n: usize, what: &'static str) -> Result<(), ProtoError> {
    if p.len() < n {
        return Err(ProtoError::Short {
            what,
            need: n,
            got: p.len(),
        });
    }
    Ok(())
}

fn names(p: &[u8], what: &'static str) -> Result<Vec<String>, ProtoError> {
    let s = std::str::from_utf8(p).map_err(|_| ProtoError::BadText { what })?;
    // ur_rtde ends its lists with a comma; a controller takes the names that are there.
    Ok(s.split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .collect())
}

fn decode_text(p: &[u8]) -> Result<Text, ProtoError> {
    let what = "text message";
    let mut at = 0;
    let mut take = |what: &'static str| -> Result<String, ProtoError> {
        at_least(&p[at..], 1, what)?;
        let n = usize::from(p[at]);
        at_least(&p[at + 1..], n, what)?;
        let s = std::str::from_utf8(&p[at + 1..at + 1 + n])
            .map_err(|_| ProtoError::BadText { what })?
            .to_string();
        at += 1 + n;
        Ok(s)
    };
    let message = take(what)?;
    let source = take("text message source")?;
    at_least(&p[at..], 1, "text message level")?;
    let level = Level::from_byte(p[at]);
    if p.len() > at + 1 {
        return Err(ProtoError::Trailing {
            what,
            extra: p.len() - at - 1,
        });
    }
    Ok(Text {
        message,
        source,
        level,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn client(p: ClientPacket) -> Vec<u8> {
        let mut out = Vec::new();
        p.encode(&mut out).unwrap();
        out
    }

    fn controller(p: ControllerPacket) -> Vec<u8> {
        let mut out = Vec::new();
        p.encode(&mut out).unwrap();
        out
    }

    #[test]
    fn client_packets_round_trip_with_the_guide_s_bytes() {
        let v = client(ClientPacket::RequestProtocolVersion { version: 2 });
        assert_eq!(v, [0, 5, b'V', 0, 2]);
        assert_eq!(client(ClientPacket::Start), [0, 3, 83]);
        assert_eq!(client(ClientPacket::Pause), [0, 3, 80]);
        assert_eq!(client(ClientPacket::GetUrcontrolVersion), [0, 3, 118]);
        let o = client(ClientPacket::SetupOutputs {
            frequency: 500.0,
            names: vec!["timestamp".into(), "actual_q".into()],
        });
        assert_eq!(&o[..3], &[0, 29, 79]); // 3 + 8 + 18
        assert_eq!(&o[3..11], &500f64.to_be_bytes());
        assert_eq!(&o[11..], b"timestamp,actual_q");
        for p in [
            ClientPacket::RequestProtocolVersion { version: 2 },
            ClientPacket::GetUrcontrolVersion,
            ClientPacket::SetupOutputs {
                frequency: 125.0,
                names: vec!["actual_q".into()],
            },
            ClientPacket::SetupInputs {
                names: vec![
                    "input_int_register_24".into(),
                    "input_double_register_0".into(),
                ],
            },
            ClientPacket::Start,
            ClientPacket::Pause,
            ClientPacket::TextMessage(Text {
                message: "hello".into(),
                source: "armada".into(),
                level: Level::Warning,
            }),
            ClientPacket::DataPackage(vec![1, 2, 3]),
        ] {
            assert_eq!(ClientPacket::decode(&client(p.clone())).unwrap(), p);
        }
        // ur_rtde's lists end with a comma.
        let mut trailing = vec![0, 0, b'I'];
        trailing.extend_from_slice(b"input_int_register_24,");
        trailing[1] = trailing.len() as u8;
        assert_eq!(
            ClientPacket::decode(&trailing).unwrap(),
            ClientPacket::SetupInputs {
                names: vec!["input_int_register_24".into()]
            }
        );
    }

    #[test]
    fn controller_packets_round_trip() {
        let v = controller(ControllerPacket::UrcontrolVersion(ControllerVersion {
            major: 5,
            minor: 11,
            bugfix: 0,
            build: 7,
        }));
        assert_eq!(v.len(), 19);
        assert_eq!(&v[..3], &[0, 19, b'v']);
        for p in [
            ControllerPacket::ProtocolVersion { accepted: true },
            ControllerPacket::UrcontrolVersion(ControllerVersion {
                major: 3,
                minor: 15,
                bugfix: 7,
                build: 106_331,
            }),
            ControllerPacket::SetupOutputs(SetupReply {
                recipe_id: 1,
                types: vec!["DOUBLE".into(), "NOT_FOUND".into()],
            }),
            ControllerPacket::SetupInputs(SetupReply {
                recipe_id: 2,
                types: vec!["INT32".into()],
            }),
            ControllerPacket::Start { accepted: true },
            ControllerPacket::Pause { accepted: false },
            ControllerPacket::TextMessage(Text {
                message: "Protective stop".into(),
                source: "Controller".into(),
                level: Level::Error,
            }),
            ControllerPacket::DataPackage(vec![1, 0, 0]),
        ] {
            assert_eq!(ControllerPacket::decode(&controller(p.clone())).unwrap(), p);
        }
    }

    #[test]
    fn malformed_packets_name_what_is_wrong() {
        assert!(matches!(
            split(&[0, 2]),
            Err(ProtoError::Short {
                need: 3,
                got: 2,
                ..
            })
        ));
        assert_eq!(
            split(&[0, 9, b'S']),
            Err(ProtoError::SizeMismatch {
                declared: 9,
                actual: 3
            })
        );
        assert_eq!(split(&[0, 3, b'X']), Err(ProtoError::UnknownType(b'X')));
        assert!(matches!(
            ControllerPacket::decode(&[0, 4, b'v', 1]),
            Err(ProtoError::Short { need: 16, .. })
        ));
        assert!(matches!(
            ClientPacket::decode(&[0, 4, b'S', 1]),
            Err(ProtoError::Trailing { extra: 1, .. })
        ));
    }
}
