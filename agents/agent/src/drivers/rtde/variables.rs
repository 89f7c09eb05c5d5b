//! The RTDE variables the emulator serves (and the driver asks for), with their types, and the
//! value tables of `robot_mode`, `safety_mode` and `runtime_state`.
//!
//! Source: the field tables of UR's "Real-Time Data Exchange (RTDE) Guide" (support article
//! 22229, <https://docs.universal-robots.com/tutorials/communication-protocol-tutorials/rtde-guide.html>).
//! A name not here is `NOT_FOUND`, as a controller answers for a variable it does not have.

use super::proto::DataType;

/// Registers of each kind (`input_int_register_0..47`, `output_double_register_0..47`, …).
pub const REGISTERS: u32 = 48;

/// The controller's outputs (what a client may list in setup outputs) other than the
/// registers, with their types.
const OUTPUTS: &[(&str, DataType)] = &[
    ("timestamp", DataType::Double),
    ("target_q", DataType::Vector6d),
    ("target_qd", DataType::Vector6d),
    ("target_qdd", DataType::Vector6d),
    ("target_current", DataType::Vector6d),
    ("target_moment", DataType::Vector6d),
    ("actual_q", DataType::Vector6d),
    ("actual_qd", DataType::Vector6d),
    ("actual_current", DataType::Vector6d),
    ("actual_current_window", DataType::Vector6d),
    ("joint_control_output", DataType::Vector6d),
    ("actual_TCP_pose", DataType::Vector6d),
    ("actual_TCP_speed", DataType::Vector6d),
    ("actual_TCP_force", DataType::Vector6d),
    ("target_TCP_pose", DataType::Vector6d),
    ("target_TCP_speed", DataType::Vector6d),
    ("actual_digital_input_bits", DataType::Uint64),
    ("joint_temperatures", DataType::Vector6d),
    ("actual_execution_time", DataType::Double),
    ("robot_mode", DataType::Int32),
    ("joint_mode", DataType::Vector6Int32),
    ("safety_mode", DataType::Int32),
    ("safety_status", DataType::Int32),
    ("actual_tool_accelerometer", DataType::Vector3d),
    ("speed_scaling", DataType::Double),
    ("target_speed_fraction", DataType::Double),
    ("actual_momentum", DataType::Double),
    ("actual_main_voltage", DataType::Double),
    ("actual_robot_voltage", DataType::Double),
    ("actual_robot_current", DataType::Double),
    ("actual_joint_voltage", DataType::Vector6d),
    ("actual_digital_output_bits", DataType::Uint64),
    ("runtime_state", DataType::Uint32),
    ("elbow_position", DataType::Vector3d),
    ("elbow_velocity", DataType::Vector3d),
    ("robot_status_bits", DataType::Uint32),
    ("safety_status_bits", DataType::Uint32),
    ("analog_io_types", DataType::Uint32),
    ("standard_analog_input0", DataType::Double),
    ("standard_analog_input1", DataType::Double),
    ("standard_analog_output0", DataType::Double),
    ("standard_analog_output1", DataType::Double),
    ("io_current", DataType::Double),
    ("tool_mode", DataType::Uint32),
    ("tool_analog_input_types", DataType::Uint32),
    ("tool_analog_input0", DataType::Double),
    ("tool_analog_input1", DataType::Double),
    ("tool_output_voltage", DataType::Int32),
    ("tool_output_current", DataType::Double),
    ("tool_temperature", DataType::Double),
    ("tcp_force_scalar", DataType::Double),
    ("output_bit_registers0_to_31", DataType::Uint32),
    ("output_bit_registers32_to_63", DataType::Uint32),
    ("input_bit_registers0_to_31", DataType::Uint32),
    ("input_bit_registers32_to_63", DataType::Uint32),
    ("ft_raw_wrench", DataType::Vector6d),
    ("payload", DataType::Double),
    ("payload_cog", DataType::Vector3d),
    ("payload_inertia", DataType::Vector6d),
    ("script_control_line", DataType::Uint32),
    ("tool_output_mode", DataType::Uint8),
    ("tool_digital_output0_mode", DataType::Uint8),
    ("tool_digital_output1_mode", DataType::Uint8),
];

/// The controller's inputs other than the registers (what a client may list in setup inputs).
const INPUTS: &[(&str, DataType)] = &[
    ("speed_slider_mask", DataType::Uint32),
    ("speed_slider_fraction", DataType::Double),
    ("standard_digital_output_mask", DataType::Uint8),
    ("standard_digital_output", DataType::Uint8),
    ("configurable_digital_output_mask", DataType::Uint8),
    ("configurable_digital_output", DataType::Uint8),
    ("tool_digital_output_mask", DataType::Uint8),
    ("tool_digital_output", DataType::Uint8),
    ("standard_analog_output_mask", DataType::Uint8),
    ("standard_analog_output_type", DataType::Uint8),
    ("standard_analog_output_0", DataType::Double),
    ("standard_analog_output_1", DataType::Double),
    ("input_bit_registers0_to_31", DataType::Uint32),
    ("input_bit_registers32_to_63", DataType::Uint32),
    ("external_force_torque", DataType::Vector6d),
];

/// A general-purpose register: which kind and its number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Register {
    /// `input_int_register_<n>`, INT32.
    InputInt(u32),
    /// `input_double_register_<n>`, DOUBLE.
    InputDouble(u32),
    /// `output_int_register_<n>`, INT32.
    OutputInt(u32),
    /// `output_double_register_<n>`, DOUBLE.
    OutputDouble(u32),
    /// `input_bit_register_<n>` or `output_bit_register_<n>` (64..127), BOOL.
    Bit {
        /// An input (client-written) bit.
        input: bool,
        /// Its number.
        n: u32,
    },
}

impl Register {
    /// The register a variable name denotes.
    pub fn parse(name: &str) -> Option<Register> {
        let num = |prefix: &str| -> Option<u32> {
            let rest = name.strip_prefix(prefix)?;
            if rest.is_empty() || (rest.len() > 1 && rest.starts_with('0')) {
                return None;
            }
            rest.parse().ok()
        };
        let reg = |n: u32| (n < REGISTERS).then_some(n);
        let bit = |n: u32| (64..128).contains(&n).then_some(n);
        if let Some(n) = num("input_int_register_").and_then(reg) {
            return Some(Register::InputInt(n));
        }
        if let Some(n) = num("input_double_register_").and_then(reg) {
            return Some(Register::InputDouble(n));
        }
        if let Some(n) = num("output_int_register_").and_then(reg) {
            return Some(Register::OutputInt(n));
        }
        if let Some(n) = num("output_double_register_").and_then(reg) {
            return Some(Register::OutputDouble(n));
        }
        if let Some(n) = num("input_bit_register_").and_then(bit) {
            return Some(Register::Bit { input: true, n });
        }
        if let Some(n) = num("output_bit_register_").and_then(bit) {
            return Some(Register::Bit { input: false, n });
        }
        None
    }

    fn data_type(self) -> DataType {
        match self {
            Register::InputInt(_) | Register::OutputInt(_) => DataType::Int32,
            Register::InputDouble(_) | Register::OutputDouble(_) => DataType::Double,
            Register::Bit { .. } => DataType::Bool,
        }
    }
}

/// The type of output `name`, `None` for a name the controller does not have. Every register
/// (input ones included) can be read as an output.
pub fn output_type(name: &str) -> Option<DataType> {
    OUTPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| Register::parse(name).map(Register::data_type))
}

/// The type of input `name`, `None` for a name a client cannot write (outputs included).
pub fn input_type(name: &str) -> Option<DataType> {
    INPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| match Register::parse(name)? {
            r @ (Register::InputInt(_) | Register::InputDouble(_)) => Some(r.data_type()),
            r @ Register::Bit { input: true, .. } => Some(r.data_type()),
            _ => None,
        })
}

/// `robot_mode` values (the guide's `ROBOT_MODE_*`).
pub mod robot_mode {
    /// `ROBOT_MODE_POWER_OFF`.
    pub const POWER_OFF: i32 = 3;
    /// `ROBOT_MODE_IDLE` (powered, brakes engaged).
    pub const IDLE: i32 = 5;
    /// `ROBOT_MODE_RUNNING`: brakes released, the robot can move.
    pub const RUNNING: i32 = 7;

    /// The guide's name of a value.
    pub fn name(v: i32) -> &'static str {
        match v {
            -1 => "NO_CONTROLLER",
            0 => "DISCONNECTED",
            1 => "CONFIRM_SAFETY",
            2 => "BOOTING",
            3 => "POWER_OFF",
            4 => "POWER_ON",
            5 => "IDLE",
            6 => "BACKDRIVE",
            7 => "RUNNING",
            8 => "UPDATING_FIRMWARE",
            _ => "unknown",
        }
    }
}

/// `safety_mode` values (the guide's `SAFETY_MODE_*`).
pub mod safety_mode {
    /// `SAFETY_MODE_NORMAL`.
    pub const NORMAL: i32 = 1;
    /// `SAFETY_MODE_REDUCED`: reduced limits, the robot still moves.
    pub const REDUCED: i32 = 2;
    /// `SAFETY_MODE_PROTECTIVE_STOP`.
    pub const PROTECTIVE_STOP: i32 = 3;

    /// What a value means, in words, for a fault reason.
    pub fn describe(v: i32) -> &'static str {
        match v {
            1 => "normal",
            2 => "reduced",
            3 => "protective stop",
            4 => "recovery mode",
            5 => "safeguard stop",
            6 => "system emergency stop",
            7 => "robot emergency stop",
            8 => "safety violation",
            9 => "safety fault",
            10 => "validate joint id",
            11 => "undefined safety mode",
            12 => "automatic mode safeguard stop",
            13 => "three-position enabling stop",
            _ => "unknown safety mode",
        }
    }
}

/// `runtime_state` values (the guide's program states).
pub mod runtime_state {
    /// `STOPPING`.
    pub const STOPPING: u32 = 0;
    /// `STOPPED`: no program runs.
    pub const STOPPED: u32 = 1;
    /// `PLAYING`: a program runs.
    pub const PLAYING: u32 = 2;

    /// The guide's name of a value.
    pub fn name(v: u32) -> &'static str {
        match v {
            0 => "STOPPING",
            1 => "STOPPED",
            2 => "PLAYING",
            3 => "PAUSING",
            4 => "PAUSED",
            5 => "RESUMING",
            _ => "unknown",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_types_what_the_driver_and_ur_rtde_ask_for_and_refuses_the_rest() {
        assert_eq!(output_type("timestamp"), Some(DataType::Double));
        assert_eq!(output_type("actual_q"), Some(DataType::Vector6d));
        assert_eq!(output_type("runtime_state"), Some(DataType::Uint32));
        assert_eq!(output_type("joint_mode"), Some(DataType::Vector6Int32));
        assert_eq!(output_type("output_int_register_47"), Some(DataType::Int32));
        assert_eq!(
            output_type("input_double_register_0"),
            Some(DataType::Double)
        );
        assert_eq!(output_type("output_int_register_48"), None);
        assert_eq!(output_type("output_int_register_07"), None);
        assert_eq!(output_type("actual_qq"), None);
        assert_eq!(input_type("input_int_register_24"), Some(DataType::Int32));
        assert_eq!(input_type("input_bit_register_64"), Some(DataType::Bool));
        assert_eq!(input_type("input_bit_register_63"), None);
        assert_eq!(input_type("output_int_register_24"), None);
        assert_eq!(input_type("actual_q"), None);
        assert_eq!(robot_mode::name(robot_mode::RUNNING), "RUNNING");
        assert_eq!(safety_mode::describe(5), "safeguard stop");
        assert_eq!(runtime_state::name(runtime_state::PLAYING), "PLAYING");
    }
}
