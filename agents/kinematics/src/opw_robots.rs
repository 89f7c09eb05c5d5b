//! Published OPW parameter sets of real arms: data apart from the solver (`opw.rs`).

use std::f64::consts::{FRAC_PI_2, PI};

use crate::opw::OpwParameters;

impl OpwParameters {
    /// ABB IRB 2600-12/1.65: 0.150, −0.115, 0, 0.445, 0.700, 0.795, 0.085 (the OPW paper's
    /// table). ABB joint zero has the forearm horizontal, so `offsets[2] = +π/2` (published
    /// convention: −90°, as in ROS-Industrial's ABB OPW files); all signs +1.
    pub const fn abb_irb2600_12_165() -> Self {
        Self::new(0.150, -0.115, 0.0, 0.445, 0.700, 0.795, 0.085)
            .with_offsets([0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0])
    }

    /// ABB IRB 4600-60/2.05: 0.175, −0.175, 0, 0.495, 0.900, 0.960, 0.135 (the OPW paper's
    /// table); ABB joint convention as for [`OpwParameters::abb_irb2600_12_165`].
    pub const fn abb_irb4600_60_205() -> Self {
        Self::new(0.175, -0.175, 0.0, 0.495, 0.900, 0.960, 0.135)
            .with_offsets([0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0])
    }

    /// ABB IRB 2400/10: 0.100, −0.135, 0, 0.615, 0.705, 0.755, 0.085, J3 offset −90° published
    /// (`offsets[2] = +π/2` here). Source: `opw_kinematics`' `makeIrb2400_10`, which its tests
    /// check against an IKFast solver of the ROS-Industrial IRB 2400 URDF.
    pub const fn abb_irb2400_10() -> Self {
        Self::new(0.100, -0.135, 0.0, 0.615, 0.705, 0.755, 0.085)
            .with_offsets([0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0])
    }

    /// ABB IRB 1300-10/1.15: 0.150, −0.040, 0, 0.544, 0.575, 0.425, 0.090, J3 offset −90°
    /// published (`offsets[2] = +π/2` here). Source: ROS-Industrial `abb_experimental`,
    /// `abb_irb1300_support/config/opw_parameters_irb1300_10_115.yaml`.
    pub const fn abb_irb1300_10_115() -> Self {
        Self::new(0.150, -0.040, 0.0, 0.544, 0.575, 0.425, 0.090)
            .with_offsets([0.0, 0.0, FRAC_PI_2, 0.0, 0.0, 0.0])
    }

    /// KUKA KR 6 R700 sixx: 0.025, −0.035, 0, 0.400, 0.315, 0.365, 0.080, J2 offset −90°
    /// published (`offsets[1] = +π/2` here), signs −1, 1, 1, −1, 1, −1. Source: the OPW paper
    /// and `opw_kinematics`' `makeKukaKR6_R700_sixx`.
    pub const fn kuka_kr6_r700_sixx() -> Self {
        Self::new(0.025, -0.035, 0.0, 0.400, 0.315, 0.365, 0.080)
            .with_offsets([0.0, FRAC_PI_2, 0.0, 0.0, 0.0, 0.0])
            .with_signs([-1.0, 1.0, 1.0, -1.0, 1.0, -1.0])
    }

    /// FANUC M-10iA: 0.15, −0.20, 0, 0.45, 0.60, 0.64, 0.10, published offsets 0, 0, −90°, 0, 0,
    /// 180° (`offsets = [0, 0, π/2, 0, 0, −π]` here), signs 1, 1, −1, −1, −1, −1. Source:
    /// ROS-Industrial `fanuc`, `fanuc_m10ia_support/config/opw_parameters_m10ia.yaml` (for its
    /// URDF, whose J3 is relative to the upper arm).
    pub const fn fanuc_m10ia() -> Self {
        Self::new(0.15, -0.20, 0.0, 0.45, 0.60, 0.64, 0.10)
            .with_offsets([0.0, 0.0, FRAC_PI_2, 0.0, 0.0, -PI])
            .with_signs([1.0, 1.0, -1.0, -1.0, -1.0, -1.0])
    }
}
