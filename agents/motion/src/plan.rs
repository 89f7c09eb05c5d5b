//! Offline planning of a whole cell: the master's path, every slave's derived path, joint
//! solutions with branch continuity, preflight checks, and group time scaling.

use armada_kinematics::KinematicsError;
use nalgebra::Isometry3;

use crate::MotionError;
use crate::cell::{Arm, Cell, Role};
use crate::coupling::{Relative, path_time};
use crate::error::LimitKind;
use crate::pose::{pose_distance, relative_error};
use crate::trajectory::{MasterPath, quintic};

/// Position tolerance for "already there" (m, rad).
const SAME_POSE: f64 = 1e-9;
/// Approach moves use this fraction of the velocity and acceleration limits.
const APPROACH_MARGIN: f64 = 0.8;
/// A joint moving more than this in one sample has jumped to another IK branch, rad.
const FLIP_MIN: f64 = 0.5;
/// Extra slow-down applied on top of the measured excess when time scaling.
const SCALE_MARGIN: f64 = 1.01;
/// Most re-planning rounds when time scaling.
const MAX_SCALE_ROUNDS: usize = 6;

/// One arm's planned samples (all arms share [`Plan::times`]).
#[derive(Debug, Clone)]
pub struct ArmPlan {
    /// The arm's id.
    pub id: String,
    /// Commanded TCP pose in the arm's own base frame, per sample.
    pub tcp: Vec<Isometry3<f64>>,
    /// Joint solution, per sample.
    pub joints: Vec<Vec<f64>>,
    /// TCP pose in the cell world from the joint solution (`W_B · FK(q) · tool`), per sample.
    pub world: Vec<Isometry3<f64>>,
    /// For slaves, t ≥ 0: error of the realised TCP against the coupling constraint applied to
    /// the leader's realised TCP, in the constraint frame: (x, y, z m; roll, pitch, yaw rad).
    pub relative_error: Vec<([f64; 3], [f64; 3])>,
}

/// Per-arm figures of a plan (written to `summary.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ArmSummary {
    /// The arm's id.
    pub id: String,
    /// Largest joint speed, rad/s.
    pub max_joint_speed: f64,
    /// 1-based joint reaching it.
    pub max_joint_speed_joint: usize,
    /// Largest joint acceleration, rad/s².
    pub max_joint_acceleration: f64,
    /// 1-based joint reaching it.
    pub max_joint_acceleration_joint: usize,
    /// Smallest distance to a position limit over the plan, rad.
    pub min_limit_margin: f64,
    /// 1-based joint with that margin.
    pub min_limit_margin_joint: usize,
    /// Smallest manipulability `sqrt(det(J Jᵀ))` over the plan.
    pub min_manipulability: f64,
    /// Largest relative-pose error against the constraint (slaves), m.
    pub max_relative_position_error: f64,
    /// Largest relative attitude error against the constraint (slaves), rad.
    pub max_relative_rotation_error: f64,
    /// The group's time-scale factor (≥ 1; 1 = as specified).
    pub time_scale: f64,
}

/// A planned cell.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Sample times, s from the start of the coordinated phase (approach samples < 0).
    pub times: Vec<f64>,
    /// Master progress u ∈ [0, 1] per sample (0 during the approach).
    pub progress: Vec<f64>,
    /// One entry per arm, in the cell's file order.
    pub arms: Vec<ArmPlan>,
    /// The factor the master's timing was slowed by (1 = as specified).
    pub time_scale: f64,
    /// Duration of the approach phase, s (0 if no slave needs one).
    pub approach: f64,
    /// Per-arm summary.
    pub summary: Vec<ArmSummary>,
}

/// The tip target for a TCP pose: `T · tool⁻¹`.
#[inline]
pub fn tip_target(arm: &Arm, tcp: &Isometry3<f64>) -> Isometry3<f64> {
    tcp * arm.tool.inverse()
}

/// Everything that does not depend on the time scale: relative laws, home poses, approaches.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The master's path in its base frame.
    pub path: MasterPath,
    /// Each arm's relative law (`None` for the master).
    pub relative: Vec<Option<Relative>>,
    /// Each arm's joints at the start of the coordinated phase (after any approach).
    pub start_joints: Vec<Vec<f64>>,
    /// Approach duration, s (shared by all arms; 0 if none needed).
    pub approach: f64,
    /// Which arms approach.
    pub approaching: Vec<bool>,
}

impl Setup {
    /// Captures relative poses and plans approaches for `cell`.
    pub fn new(cell: &Cell) -> Result<Setup, MotionError> {
        let n = cell.arms.len();
        let home_world: Vec<Isometry3<f64>> = cell
            .arms
            .iter()
            .map(|a| a.tcp(&a.home).map(|t| a.base * t))
            .collect::<Result<_, _>>()
            .map_err(|e| robot(cell, cell.master, e))?;
        let master = &cell.arms[cell.master];
        let task = match &master.role {
            Role::Master { task } => task.clone(),
            Role::Slave { .. } => Vec::new(),
        };
        let path = MasterPath::new(master.base.inverse() * home_world[cell.master], task);

        let mut world0 = home_world.clone();
        let mut relative: Vec<Option<Relative>> = vec![None; n];
        for &i in &cell.order {
            if let Role::Slave {
                leader, coupling, ..
            } = &cell.arms[i].role
            {
                let rel = Relative::capture(coupling, &world0[*leader], &home_world[i]);
                world0[i] = world0[*leader] * rel.at(0.0, 0.0);
                if let Some(d) = rel.duration()
                    && d > path.duration() + 1e-9
                    && !coupling.waits()
                {
                    return Err(MotionError::PathTooLong {
                        arm: cell.arms[i].id.to_string(),
                        path: d,
                        task: path.duration(),
                    });
                }
                relative[i] = Some(rel);
            }
        }

        let mut start_joints: Vec<Vec<f64>> = cell.arms.iter().map(|a| a.home.clone()).collect();
        let mut approaching = vec![false; n];
        let mut approach: f64 = 0.0;
        for (i, arm) in cell.arms.iter().enumerate() {
            let target = arm.base.inverse() * world0[i];
            let here = arm.base.inverse() * home_world[i];
            let (dt, dr) = pose_distance(&target, &here);
            if dt <= SAME_POSE && dr <= SAME_POSE {
                continue;
            }
            let q0 = arm
                .solver
                .solve_near(&tip_target(arm, &target), &arm.home, None)
                .map_err(|e| ik_failure(arm, 0.0, e))?;
            let mut needed: f64 = 0.0;
            for (j, joint) in arm.chain().joints().iter().enumerate() {
                let d = (q0[j] - arm.home[j]).abs();
                let v = joint.limits.velocity * APPROACH_MARGIN;
                let a = arm.acceleration[j] * APPROACH_MARGIN;
                // Quintic: peak speed 1.875 Δ/T, peak acceleration 5.7735 Δ/T².
                if d > 0.0 {
                    needed = needed.max(1.875 * d / v).max((5.773_502_7 * d / a).sqrt());
                }
            }
            approaching[i] = true;
            start_joints[i] = q0;
            approach = approach.max(needed.max(0.5));
        }
        let approach = if approach > 0.0 {
            (approach / cell.period - 1e-9).ceil() * cell.period
        } else {
            0.0
        };
        Ok(Setup {
            path,
            relative,
            start_joints,
            approach,
            approaching,
        })
    }
}

/// A preflight error for an IK failure of `arm` at time `t`.
pub fn ik_failure(arm: &Arm, t: f64, e: KinematicsError) -> MotionError {
    match e {
        KinematicsError::JointLimit {
            joint,
            value,
            lower,
            upper,
            ..
        } => MotionError::Limit {
            arm: arm.id.to_string(),
            time: t,
            joint: joint + 1,
            kind: LimitKind::Position,
            value,
            limit: if value < lower { lower } else { upper },
        },
        other => MotionError::Unreachable {
            arm: arm.id.to_string(),
            time: t,
            detail: other.to_string(),
        },
    }
}

fn robot(cell: &Cell, i: usize, source: KinematicsError) -> MotionError {
    MotionError::Robot {
        file: cell.file.clone(),
        arm: cell.arms[i].id.to_string(),
        source,
    }
}

/// Plans `cell`: the approach, the coordinated phase, preflight, and (if the cell allows it)
/// time scaling. Fails with the first preflight violation if the path cannot be executed.
pub fn plan(cell: &Cell) -> Result<Plan, MotionError> {
    plan_with(cell, None)
}

/// Like [`plan`], stopping the coordinated phase after `limit` s if given (shortened test runs).
pub fn plan_with(cell: &Cell, limit: Option<f64>) -> Result<Plan, MotionError> {
    let setup = Setup::new(cell)?;
    let mut scale = 1.0;
    for _round in 0..MAX_SCALE_ROUNDS {
        let plan = sample(cell, &setup, scale, limit)?;
        match check(cell, &plan)? {
            None => return Ok(finish(cell, plan, scale, &setup)),
            Some((ratio, violation)) => {
                if !cell.time_scaling {
                    return Err(violation);
                }
                tracing::info!(ratio, scale, "slowing the group to fit the joint limits");
                scale *= ratio * SCALE_MARGIN;
            }
        }
    }
    // Still too fast after the rounds: report what remains.
    let plan = sample(cell, &setup, scale, limit)?;
    match check(cell, &plan)? {
        None => Ok(finish(cell, plan, scale, &setup)),
        Some((_, violation)) => Err(violation),
    }
}

/// Samples every arm at every period at time scale `scale`.
fn sample(cell: &Cell, setup: &Setup, scale: f64, limit: Option<f64>) -> Result<Plan, MotionError> {
    let period = cell.period;
    let n_approach = (setup.approach / period).round() as i64;
    // The later of the master's task and a relative path it waits for.
    let mut end = setup.duration() * scale;
    if let Some(l) = limit {
        end = end.min(l.max(0.0));
    }
    let n_coord = (end / period - 1e-9).ceil().max(0.0) as i64;
    let mut times = Vec::with_capacity((n_approach + n_coord + 1) as usize);
    for k in -n_approach..=n_coord {
        // Rounded to the nanosecond so that the CSV's t column reads as typed multiples.
        times.push((k as f64 * period * 1e9).round() / 1e9);
    }
    let mut arms: Vec<ArmPlan> = cell
        .arms
        .iter()
        .map(|a| ArmPlan {
            id: a.id.to_string(),
            tcp: Vec::with_capacity(times.len()),
            joints: Vec::with_capacity(times.len()),
            world: Vec::with_capacity(times.len()),
            relative_error: Vec::new(),
        })
        .collect();
    let mut progress = Vec::with_capacity(times.len());
    let mut prev: Vec<Vec<f64>> = cell.arms.iter().map(|a| a.home.clone()).collect();
    let mut world_cmd = vec![Isometry3::identity(); cell.arms.len()];

    for &t in &times {
        if t < -1e-12 {
            // Approach: joint-space quintic for arms that need it, the others hold.
            let tau = (t + setup.approach) / setup.approach;
            let (s, _, _) = quintic(tau);
            for (i, arm) in cell.arms.iter().enumerate() {
                let q: Vec<f64> = if setup.approaching[i] {
                    arm.home
                        .iter()
                        .zip(&setup.start_joints[i])
                        .map(|(h, e)| h + (e - h) * s)
                        .collect()
                } else {
                    arm.home.clone()
                };
                let tcp = arm.tcp(&q).map_err(|e| robot(cell, i, e))?;
                push(&mut arms[i], arm, tcp, q.clone());
                prev[i] = q;
            }
            progress.push(0.0);
            continue;
        }
        let ms = setup.path.sample(t, scale);
        progress.push(ms.progress);
        for &i in &cell.order {
            let arm = &cell.arms[i];
            let constrained = match arm.role {
                Role::Slave { leader, .. } => {
                    setup.constraint(i, &world_cmd[leader], path_time(t, scale), ms.progress)
                }
                Role::Master { .. } => None,
            };
            let tcp = match constrained {
                Some(w) => {
                    world_cmd[i] = w;
                    arm.base.inverse() * w
                }
                None => {
                    world_cmd[i] = arm.base * ms.pose;
                    ms.pose
                }
            };
            let q = arm
                .solver
                .solve_near(&tip_target(arm, &tcp), &prev[i], None)
                .map_err(|e| ik_failure(arm, t, e))?;
            push(&mut arms[i], arm, tcp, q.clone());
            prev[i] = q;
        }
    }
    Ok(Plan {
        times,
        progress,
        arms,
        time_scale: scale,
        approach: setup.approach,
        summary: Vec::new(),
    })
}

fn push(plan: &mut ArmPlan, arm: &Arm, tcp: Isometry3<f64>, q: Vec<f64>) {
    // The world pose from the joints actually commanded (FK of the solution).
    let world = arm
        .tcp(&q)
        .map(|t| arm.base * t)
        .unwrap_or_else(|_| arm.base * tcp);
    plan.tcp.push(tcp);
    plan.joints.push(q);
    plan.world.push(world);
}

/// Preflight: position limits, branch flips (hard failures), then velocity and acceleration.
/// Returns `None` if everything fits, or the ratio by which the worst velocity/acceleration
/// excess needs the group slowed, with the violation to report if it may not be.
fn check(cell: &Cell, plan: &Plan) -> Result<Option<(f64, MotionError)>, MotionError> {
    let dt = cell.period;
    let mut worst: Option<(f64, MotionError)> = None;
    for (arm, ap) in cell.arms.iter().zip(&plan.arms) {
        let joints = arm.chain().joints();
        for (k, q) in ap.joints.iter().enumerate() {
            let t = plan.times[k];
            for (j, (v, joint)) in q.iter().zip(joints).enumerate() {
                if !joint.limits.contains(*v, 1e-9) {
                    let limit = if *v < joint.limits.lower {
                        joint.limits.lower
                    } else {
                        joint.limits.upper
                    };
                    return Err(MotionError::Limit {
                        arm: arm.id.to_string(),
                        time: t,
                        joint: j + 1,
                        kind: LimitKind::Position,
                        value: *v,
                        limit,
                    });
                }
            }
            if k == 0 {
                continue;
            }
            let p = &ap.joints[k - 1];
            for (j, joint) in joints.iter().enumerate() {
                let step = (q[j] - p[j]).abs();
                let vmax = joint.limits.velocity;
                if step > FLIP_MIN.max(4.0 * vmax * dt) {
                    return Err(MotionError::BranchFlip {
                        arm: arm.id.to_string(),
                        time: t,
                        joint: j + 1,
                        step,
                    });
                }
                // Keep the worst excess, as the slow-down ratio it needs.
                let mut consider = |ratio: f64, kind: LimitKind, value: f64, limit: f64| {
                    if worst.as_ref().is_none_or(|w| ratio > w.0) {
                        worst = Some((
                            ratio,
                            MotionError::Limit {
                                arm: arm.id.to_string(),
                                time: t,
                                joint: j + 1,
                                kind,
                                value,
                                limit,
                            },
                        ));
                    }
                };
                let v = step / dt;
                if v > vmax * (1.0 + 1e-9) {
                    consider(v / vmax, LimitKind::Velocity, v, vmax);
                }
                if k + 1 < ap.joints.len() {
                    let n = &ap.joints[k + 1];
                    let a = (n[j] - 2.0 * q[j] + p[j]).abs() / (dt * dt);
                    let amax = arm.acceleration[j];
                    if a > amax * (1.0 + 1e-9) {
                        consider((a / amax).sqrt(), LimitKind::Acceleration, a, amax);
                    }
                }
            }
        }
    }
    Ok(worst)
}

/// Relative errors and the summary.
fn finish(cell: &Cell, mut plan: Plan, scale: f64, setup: &Setup) -> Plan {
    let dt = cell.period;
    let first_coord = plan.times.iter().position(|t| *t >= -1e-12).unwrap_or(0);
    // Relative errors of the realised slave poses against the constraint on the realised leader.
    for (i, arm) in cell.arms.iter().enumerate() {
        let Role::Slave { leader, .. } = arm.role else {
            continue;
        };
        let errs: Vec<([f64; 3], [f64; 3])> = (first_coord..plan.times.len())
            .filter_map(|k| {
                let t = path_time(plan.times[k], scale);
                let constraint =
                    setup.constraint(i, &plan.arms[leader].world[k], t, plan.progress[k])?;
                Some(relative_error(&constraint, &plan.arms[i].world[k]))
            })
            .collect();
        plan.arms[i].relative_error = errs;
    }
    plan.summary = cell
        .arms
        .iter()
        .zip(&plan.arms)
        .map(|(arm, ap)| summarise(arm, ap, dt, scale))
        .collect();
    plan.time_scale = scale;
    plan
}

fn summarise(arm: &Arm, ap: &ArmPlan, dt: f64, scale: f64) -> ArmSummary {
    let joints = arm.chain().joints();
    let mut s = ArmSummary {
        id: arm.id.to_string(),
        max_joint_speed: 0.0,
        max_joint_speed_joint: 1,
        max_joint_acceleration: 0.0,
        max_joint_acceleration_joint: 1,
        min_limit_margin: f64::INFINITY,
        min_limit_margin_joint: 1,
        min_manipulability: f64::INFINITY,
        max_relative_position_error: 0.0,
        max_relative_rotation_error: 0.0,
        time_scale: scale,
    };
    let mut jac = nalgebra::Matrix6xX::zeros(arm.chain().dof());
    for (k, q) in ap.joints.iter().enumerate() {
        for (j, joint) in joints.iter().enumerate() {
            let m = joint.limits.margin(q[j]);
            if m < s.min_limit_margin {
                s.min_limit_margin = m;
                s.min_limit_margin_joint = j + 1;
            }
            if k > 0 {
                let v = (q[j] - ap.joints[k - 1][j]).abs() / dt;
                if v > s.max_joint_speed {
                    s.max_joint_speed = v;
                    s.max_joint_speed_joint = j + 1;
                }
                if k + 1 < ap.joints.len() {
                    let a =
                        (ap.joints[k + 1][j] - 2.0 * q[j] + ap.joints[k - 1][j]).abs() / (dt * dt);
                    if a > s.max_joint_acceleration {
                        s.max_joint_acceleration = a;
                        s.max_joint_acceleration_joint = j + 1;
                    }
                }
            }
        }
        if arm.chain().jacobian_into(q, &mut jac).is_ok() {
            s.min_manipulability = s
                .min_manipulability
                .min(armada_kinematics::manipulability(&jac));
        }
    }
    for (p, r) in &ap.relative_error {
        let pn = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let rn = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        s.max_relative_position_error = s.max_relative_position_error.max(pn);
        s.max_relative_rotation_error = s.max_relative_rotation_error.max(rn);
    }
    if !s.min_limit_margin.is_finite() {
        s.min_limit_margin = 0.0;
    }
    if !s.min_manipulability.is_finite() {
        s.min_manipulability = 0.0;
    }
    s
}
