//! The EGM wire format: the messages of ABB's `egm.proto` (package `abb.egm`, "ABB sensor
//! interface V1.1", proto2) that joint-mode position guidance uses, written as prost derive
//! structs with the proto's field numbers and types, so no `protoc` runs at build time.
//!
//! Units are the proto's, not armada's: joints in degrees (mm for linear axes), joint speeds in
//! degrees/s, Cartesian positions in mm, `EgmHeader::tm` in ms, [`EgmClock`] in s + µs since
//! the Unix epoch. The driver converts at this boundary.
//!
//! proto2 details kept: repeated scalars are unpacked (the proto has no `[packed = true]`), and
//! `required` fields are plain values (prost encodes them always and does not enforce presence
//! on decode). Messages and fields the joint mode does not use (`EgmSensorPathCorr`,
//! `EgmPathCorr`) are left out; a decoder skips unknown fields, so leaving them out changes
//! nothing on the wire.

// Field names are the proto's (camelCase on the wire does not matter to protobuf, which
// identifies fields by number); the Rust names are snake_case.

/// Type of an EGM message (`EgmHeader.MessageType`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum MessageType {
    /// `MSGTYPE_UNDEFINED`.
    Undefined = 0,
    /// `MSGTYPE_COMMAND` (reserved by ABB for future use).
    Command = 1,
    /// `MSGTYPE_DATA`: sent by the robot controller.
    Data = 2,
    /// `MSGTYPE_CORRECTION`: sent by the sensor for position guidance.
    Correction = 3,
    /// `MSGTYPE_PATH_CORRECTION`: sent by the sensor for path correction.
    PathCorrection = 4,
}

/// `EgmHeader`: sequence number, send time and message type.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmHeader {
    /// Sequence number (to find lost messages).
    #[prost(uint32, optional, tag = "1")]
    pub seqno: Option<u32>,
    /// Sender's time stamp, ms.
    #[prost(uint32, optional, tag = "2")]
    pub tm: Option<u32>,
    /// [`MessageType`] as its number.
    #[prost(enumeration = "MessageType", optional, tag = "3")]
    pub mtype: Option<i32>,
}

/// `EgmCartesian`: a position, mm.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmCartesian {
    /// x, mm.
    #[prost(double, required, tag = "1")]
    pub x: f64,
    /// y, mm.
    #[prost(double, required, tag = "2")]
    pub y: f64,
    /// z, mm.
    #[prost(double, required, tag = "3")]
    pub z: f64,
}

/// `EgmQuaternion`: an orientation (u0 is the scalar part).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmQuaternion {
    /// Scalar part.
    #[prost(double, required, tag = "1")]
    pub u0: f64,
    /// x part.
    #[prost(double, required, tag = "2")]
    pub u1: f64,
    /// y part.
    #[prost(double, required, tag = "3")]
    pub u2: f64,
    /// z part.
    #[prost(double, required, tag = "4")]
    pub u3: f64,
}

/// `EgmEuler`: an orientation as Euler angles, degrees.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmEuler {
    /// About x, degrees.
    #[prost(double, required, tag = "1")]
    pub x: f64,
    /// About y, degrees.
    #[prost(double, required, tag = "2")]
    pub y: f64,
    /// About z, degrees.
    #[prost(double, required, tag = "3")]
    pub z: f64,
}

/// `EgmClock`: a time since 1 Jan 1970, s + µs.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmClock {
    /// Whole seconds.
    #[prost(uint64, required, tag = "1")]
    pub sec: u64,
    /// Microseconds within the second.
    #[prost(uint64, required, tag = "2")]
    pub usec: u64,
}

/// `EgmPose`: a TCP pose relative to the correction frame.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmPose {
    /// Position, mm.
    #[prost(message, optional, tag = "1")]
    pub pos: Option<EgmCartesian>,
    /// Orientation as a quaternion.
    #[prost(message, optional, tag = "2")]
    pub orient: Option<EgmQuaternion>,
    /// Orientation as Euler angles (takes priority over `orient` when both are sent).
    #[prost(message, optional, tag = "3")]
    pub euler: Option<EgmEuler>,
}

/// `EgmCartesianSpeed`: six speed values, mm/s or degrees/s.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmCartesianSpeed {
    /// The values.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub value: Vec<f64>,
}

/// `EgmJoints`: joint values, degrees (or degrees/s in [`EgmSpeedRef`]).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmJoints {
    /// One value per joint.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub joints: Vec<f64>,
}

/// `EgmPlanned`: a planned position (controller → sensor when streaming, sensor → controller
/// in position guidance).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmPlanned {
    /// Robot joints, degrees.
    #[prost(message, optional, tag = "1")]
    pub joints: Option<EgmJoints>,
    /// TCP pose.
    #[prost(message, optional, tag = "2")]
    pub cartesian: Option<EgmPose>,
    /// Additional axes, degrees or mm.
    #[prost(message, optional, tag = "3")]
    pub external_joints: Option<EgmJoints>,
    /// The time the position belongs to.
    #[prost(message, optional, tag = "4")]
    pub time: Option<EgmClock>,
}

/// `EgmSpeedRef`: speed references (sensor → controller).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmSpeedRef {
    /// Robot joint speeds, degrees/s.
    #[prost(message, optional, tag = "1")]
    pub joints: Option<EgmJoints>,
    /// TCP speeds, mm/s and degrees/s.
    #[prost(message, optional, tag = "2")]
    pub cartesians: Option<EgmCartesianSpeed>,
    /// Additional axis speeds.
    #[prost(message, optional, tag = "3")]
    pub external_joints: Option<EgmJoints>,
}

/// `EgmFeedBack`: the measured position (controller → sensor).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmFeedBack {
    /// Robot joints, degrees.
    #[prost(message, optional, tag = "1")]
    pub joints: Option<EgmJoints>,
    /// TCP pose.
    #[prost(message, optional, tag = "2")]
    pub cartesian: Option<EgmPose>,
    /// Additional axes, degrees or mm.
    #[prost(message, optional, tag = "3")]
    pub external_joints: Option<EgmJoints>,
    /// The controller's time of the measurement.
    #[prost(message, optional, tag = "4")]
    pub time: Option<EgmClock>,
}

/// `EgmMotorState.MotorStateType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum MotorStateType {
    /// `MOTORS_UNDEFINED`.
    Undefined = 0,
    /// `MOTORS_ON`.
    On = 1,
    /// `MOTORS_OFF`.
    Off = 2,
}

/// `EgmMotorState`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmMotorState {
    /// [`MotorStateType`] as its number.
    #[prost(enumeration = "MotorStateType", required, tag = "1")]
    pub state: i32,
}

/// `EgmMCIState.MCIStateType`: the state of EGM's motion control interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum MciStateType {
    /// `MCI_UNDEFINED`.
    Undefined = 0,
    /// `MCI_ERROR`.
    Error = 1,
    /// `MCI_STOPPED`.
    Stopped = 2,
    /// `MCI_RUNNING`: EGM is guiding the robot.
    Running = 3,
}

/// `EgmMCIState`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmMciState {
    /// [`MciStateType`] as its number.
    #[prost(enumeration = "MciStateType", required, tag = "1")]
    pub state: i32,
}

/// `EgmRapidCtrlExecState.RapidCtrlExecStateType`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum RapidCtrlExecStateType {
    /// `RAPID_UNDEFINED`.
    Undefined = 0,
    /// `RAPID_STOPPED`.
    Stopped = 1,
    /// `RAPID_RUNNING`.
    Running = 2,
}

/// `EgmRapidCtrlExecState`: the RAPID program's execution state.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmRapidCtrlExecState {
    /// [`RapidCtrlExecStateType`] as its number.
    #[prost(enumeration = "RapidCtrlExecStateType", required, tag = "1")]
    pub state: i32,
}

/// `EgmTestSignals`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmTestSignals {
    /// The signals' values.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub signals: Vec<f64>,
}

/// `EgmMeasuredForce`: six force values.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmMeasuredForce {
    /// The values.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub force: Vec<f64>,
}

/// `EgmRobot`: the controller's message to the sensor, every EGM cycle.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmRobot {
    /// Header (`mtype` = `MSGTYPE_DATA`).
    #[prost(message, optional, tag = "1")]
    pub header: Option<EgmHeader>,
    /// Measured position.
    #[prost(message, optional, tag = "2")]
    pub feed_back: Option<EgmFeedBack>,
    /// The controller's planned position.
    #[prost(message, optional, tag = "3")]
    pub planned: Option<EgmPlanned>,
    /// Motors on or off.
    #[prost(message, optional, tag = "4")]
    pub motor_state: Option<EgmMotorState>,
    /// EGM's state.
    #[prost(message, optional, tag = "5")]
    pub mci_state: Option<EgmMciState>,
    /// Whether the robot is within the convergence condition of its target.
    #[prost(bool, optional, tag = "6")]
    pub mci_convergence_met: Option<bool>,
    /// Test signals.
    #[prost(message, optional, tag = "7")]
    pub test_signals: Option<EgmTestSignals>,
    /// RAPID's execution state.
    #[prost(message, optional, tag = "8")]
    pub rapid_exec_state: Option<EgmRapidCtrlExecState>,
    /// Measured force.
    #[prost(message, optional, tag = "9")]
    pub measured_force: Option<EgmMeasuredForce>,
    /// Utilisation of the EGM path correction.
    #[prost(double, optional, tag = "10")]
    pub utilization_rate: Option<f64>,
}

/// `EgmSensor`: the sensor's message to the controller in position guidance.
#[derive(Clone, PartialEq, prost::Message)]
pub struct EgmSensor {
    /// Header (`mtype` = `MSGTYPE_CORRECTION`).
    #[prost(message, optional, tag = "1")]
    pub header: Option<EgmHeader>,
    /// Where the robot should be at its next cycle.
    #[prost(message, optional, tag = "2")]
    pub planned: Option<EgmPlanned>,
    /// Speed references.
    #[prost(message, optional, tag = "3")]
    pub speed_ref: Option<EgmSpeedRef>,
}
