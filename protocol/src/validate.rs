//! Validation rules shared by [`encode`](crate::encode) and [`decode`](crate::decode).
//!
//! A message that fails these rules is never put on the wire and never handed to the caller
//! after decoding: both directions call [`Validate::validate`].

use crate::error::{ProtocolError, SegmentProblem, clip};

/// Maximum length of a key-expression segment (cell name, arm id), in bytes.
pub const MAX_SEGMENT_LEN: usize = 64;

/// Maximum length of a free-text field (reasons, issuer, model name), in bytes of UTF-8.
pub const MAX_TEXT_BYTES: usize = 1024;

/// Largest allowed distance of a quaternion's norm from 1.
pub const QUAT_NORM_TOLERANCE: f64 = 1e-6;

/// Checks a value against the protocol's rules.
///
/// Implemented by every message type and by [`Message`](crate::Message). The codec calls it on
/// both encode and decode; call it yourself to check a message before it reaches the codec.
pub trait Validate {
    /// `Ok(())` if every rule holds, otherwise the first violation found.
    fn validate(&self) -> Result<(), ProtocolError>;
}

/// Why `s` is not a valid key-expression segment (1–64 bytes of `[A-Za-z0-9_-]`, not starting
/// with `_`), or `None` if it is one. The one rule behind [`ArmId`](crate::ArmId),
/// [`CellName`](crate::CellName) and any other name that must fit in a key segment.
///
/// ```
/// use armada_protocol::{SegmentProblem, segment_problem};
/// assert_eq!(segment_problem("rack-2"), None);
/// assert_eq!(segment_problem("_group"), Some(SegmentProblem::Reserved));
/// ```
pub fn segment_problem(s: &str) -> Option<SegmentProblem> {
    if s.is_empty() {
        return Some(SegmentProblem::Empty);
    }
    if s.len() > MAX_SEGMENT_LEN {
        return Some(SegmentProblem::TooLong { len: s.len() });
    }
    if let Some((index, ch)) = s
        .char_indices()
        .find(|&(_, c)| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
    {
        return Some(SegmentProblem::InvalidChar { ch, index });
    }
    if s.starts_with('_') {
        return Some(SegmentProblem::Reserved);
    }
    None
}

/// [`segment_problem`] as a [`ProtocolError::InvalidSegment`] naming `field`.
pub(crate) fn check_segment(s: &str, field: &'static str) -> Result<(), ProtocolError> {
    match segment_problem(s) {
        None => Ok(()),
        Some(problem) => Err(ProtocolError::InvalidSegment {
            field,
            value: clip(s, 80),
            problem,
        }),
    }
}

/// Check a free-text field's length.
pub(crate) fn check_text(s: &str, field: &'static str) -> Result<(), ProtocolError> {
    if s.len() > MAX_TEXT_BYTES {
        Err(ProtocolError::TextTooLong {
            field,
            len: s.len(),
            max: MAX_TEXT_BYTES,
        })
    } else {
        Ok(())
    }
}

/// Check that `v` is neither NaN nor infinite.
pub(crate) fn check_finite(v: f64, field: &'static str) -> Result<(), ProtocolError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ProtocolError::NonFinite { field })
    }
}

/// Check every element of `values`, naming element `i` by `names[i]`.
pub(crate) fn check_all_finite<const N: usize>(
    values: &[f64; N],
    names: &[&'static str; N],
) -> Result<(), ProtocolError> {
    values
        .iter()
        .zip(names)
        .try_for_each(|(&v, &name)| check_finite(v, name))
}

/// Field names for the parts of one [`Pose`](crate::Pose) inside a message.
pub(crate) struct PoseFields {
    pub(crate) translation: [&'static str; 3],
    pub(crate) quat: [&'static str; 4],
    pub(crate) quat_whole: &'static str,
}

/// Build the [`PoseFields`] of a pose field called `$p`.
macro_rules! pose_fields {
    ($p:literal) => {
        $crate::validate::PoseFields {
            translation: [
                concat!($p, ".translation[0]"),
                concat!($p, ".translation[1]"),
                concat!($p, ".translation[2]"),
            ],
            quat: [
                concat!($p, ".quat[0]"),
                concat!($p, ".quat[1]"),
                concat!($p, ".quat[2]"),
                concat!($p, ".quat[3]"),
            ],
            quat_whole: concat!($p, ".quat"),
        }
    };
}
pub(crate) use pose_fields;

/// Check a translation + quaternion pair: all finite, quaternion unit.
pub(crate) fn check_pose(
    translation: &[f64; 3],
    quat: &[f64; 4],
    names: &PoseFields,
) -> Result<(), ProtocolError> {
    check_all_finite(translation, &names.translation)?;
    check_all_finite(quat, &names.quat)?;
    let norm = quat.iter().map(|c| c * c).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
        return Err(ProtocolError::NonUnitQuaternion {
            field: names.quat_whole,
            norm,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_follow_the_key_expression_rules() {
        assert_eq!(segment_problem("left-arm_2"), None);
        assert_eq!(segment_problem("A"), None);
        assert_eq!(segment_problem("-x"), None);
        assert_eq!(segment_problem(&"a".repeat(64)), None);
        assert_eq!(segment_problem(""), Some(SegmentProblem::Empty));
        assert_eq!(
            segment_problem(&"a".repeat(65)),
            Some(SegmentProblem::TooLong { len: 65 })
        );
        assert_eq!(segment_problem("_group"), Some(SegmentProblem::Reserved));
        assert_eq!(
            segment_problem("a/b"),
            Some(SegmentProblem::InvalidChar { ch: '/', index: 1 })
        );
        assert_eq!(
            segment_problem("*"),
            Some(SegmentProblem::InvalidChar { ch: '*', index: 0 })
        );
        assert_eq!(
            segment_problem("arm é"),
            Some(SegmentProblem::InvalidChar { ch: ' ', index: 3 })
        );
    }

    #[test]
    fn text_limit_is_in_bytes() {
        assert!(check_text(&"a".repeat(MAX_TEXT_BYTES), "t").is_ok());
        // 513 two-byte characters: 1026 bytes.
        assert_eq!(
            check_text(&"é".repeat(513), "t"),
            Err(ProtocolError::TextTooLong {
                field: "t",
                len: 1026,
                max: MAX_TEXT_BYTES
            })
        );
    }

    #[test]
    fn quaternion_tolerance_is_on_the_norm() {
        const F: PoseFields = pose_fields!("p");
        let t = [0.0; 3];
        assert!(check_pose(&t, &[1.0, 0.0, 0.0, 0.0], &F).is_ok());
        assert!(check_pose(&t, &[1.0 + 0.9e-6, 0.0, 0.0, 0.0], &F).is_ok());
        assert!(matches!(
            check_pose(&t, &[1.0 + 2e-6, 0.0, 0.0, 0.0], &F),
            Err(ProtocolError::NonUnitQuaternion {
                field: "p.quat",
                ..
            })
        ));
        assert_eq!(
            check_pose(&t, &[f64::NAN, 0.0, 0.0, 0.0], &F),
            Err(ProtocolError::NonFinite { field: "p.quat[0]" })
        );
    }
}
