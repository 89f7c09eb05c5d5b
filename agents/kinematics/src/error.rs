//! The one error type of this crate.

use std::path::PathBuf;

/// Everything that can go wrong loading a chain or solving its kinematics.
///
/// Variants carry the structured facts (file, link, joint, value, limit) so that callers can
/// report them or react to them without parsing text.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        /// The file that was asked for.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A link's `<collision>` element cannot be used.
    #[error("collision geometry of link `{link}`: {detail}")]
    InvalidCollision {
        /// The link.
        link: String,
        /// What is wrong with it.
        detail: String,
    },
    /// A link's collision mesh cannot be found or read.
    #[error("collision mesh of link `{link}` ({file}): {detail}")]
    Mesh {
        /// The link.
        link: String,
        /// The mesh's filename as the URDF names it.
        file: String,
        /// What is wrong (where it was looked for, why it cannot be read).
        detail: String,
    },
    /// The URDF text is not valid URDF XML.
    #[error("invalid URDF{}: {detail}", origin_suffix(.path))]
    UrdfParse {
        /// The file, if the URDF came from one.
        path: Option<PathBuf>,
        /// The parser's message.
        detail: String,
    },
    /// A link that was asked for (or that a joint refers to) does not exist.
    #[error("{role} link `{link}` not found in the URDF; links are: {}", .candidates.join(", "))]
    MissingLink {
        /// Which link was asked for: "base", "tip" or "parent".
        role: &'static str,
        /// The missing link's name.
        link: String,
        /// The links the URDF does have.
        candidates: Vec<String>,
    },
    /// The default base or tip is ambiguous: the tree has several roots or several leaves.
    #[error("the URDF has several {role} candidates ({}); choose one with --{role}", .candidates.join(", "))]
    AmbiguousLink {
        /// "base" (several roots) or "tip" (several leaves).
        role: &'static str,
        /// The possible choices.
        candidates: Vec<String>,
    },
    /// The tip link is not below the base link in the tree.
    #[error("tip link `{tip}` is not a descendant of base link `{base}`")]
    NotAChain {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
    },
    /// A joint on the chain uses a URDF feature this crate does not support.
    #[error("joint `{joint}` on the chain is unsupported: {reason}")]
    UnsupportedJoint {
        /// The joint's name.
        joint: String,
        /// What is unsupported (mimic, floating, planar, ...).
        reason: String,
    },
    /// A number in the URDF is not finite or not meaningful (a zero axis, NaN, inf, lower > upper).
    #[error("joint `{joint}`: invalid {field}: {detail}")]
    InvalidJoint {
        /// The joint's name.
        joint: String,
        /// The field, e.g. "origin xyz", "axis", "limit".
        field: &'static str,
        /// What is wrong with it.
        detail: String,
    },
    /// The chain has more movable joints than [`crate::MAX_DOF`], or none at all.
    #[error("chain from `{base}` to `{tip}` has {dof} movable joints; supported are 1..={max}")]
    DofOutOfRange {
        /// The base link.
        base: String,
        /// The tip link.
        tip: String,
        /// Its number of movable joints.
        dof: usize,
        /// The largest supported number.
        max: usize,
    },
    /// A joint vector has the wrong length for the chain.
    #[error("expected {expected} joint values, got {got}")]
    WrongJointCount {
        /// The chain's number of movable joints.
        expected: usize,
        /// The number given.
        got: usize,
    },
    /// A joint value is not a finite number.
    #[error("joint {index} value is not finite ({value})")]
    NonFiniteJoint {
        /// Zero-based index of the joint.
        index: usize,
        /// The value given.
        value: f64,
    },
    /// A target pose is not finite.
    #[error("target pose is not finite")]
    NonFinitePose,
    /// No joint vector inside the limits reaches the pose.
    #[error("pose unreachable: {reason}")]
    Unreachable {
        /// Why: out of the workspace, only outside the joint limits, or numeric IK did not converge.
        reason: String,
    },
    /// Solutions exist, but none is within the allowed step of the previous joint vector.
    #[error(
        "no IK solution within {max_step} rad of the previous joints (nearest moves joint {joint} by {step} rad)"
    )]
    StepTooLarge {
        /// The allowed largest single-joint move, rad (or m for prismatic joints).
        max_step: f64,
        /// The smallest achievable largest single-joint move.
        step: f64,
        /// Zero-based index of the joint that moves most in that nearest solution.
        joint: usize,
    },
    /// The operation needs a closed-form solver and this chain has none (it uses numeric IK).
    #[error("this chain has no closed-form IK (it is solved numerically)")]
    NotClosedForm,
    /// A joint value lies outside its limits.
    #[error("joint {joint} (`{name}`) at {value} is outside its limits [{lower}, {upper}]")]
    JointLimit {
        /// Zero-based index of the joint.
        joint: usize,
        /// The joint's URDF name.
        name: String,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
}

fn origin_suffix(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => format!(" in {}", p.display()),
        None => String::new(),
    }
}
