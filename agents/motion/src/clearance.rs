//! Clearance in preflight: at every sample of the plan, the least distance between every pair
//! of arms' collision bodies (their URDF `<collision>` shapes and their tools' `tool_geometry`,
//! placed by the sample's joints and each arm's base), between every arm and every
//! `[[obstacle]]`, and between an arm's own bodies (self-collision). Pairs of bodies the cell
//! `allow`s are not measured, nor, within one arm, bodies on the same or neighbouring chain
//! frames (they meet at their joint by construction) and bodies that already overlap at the
//! arm's home pose (envelopes that overlap by design, as MoveIt's "default" collisions). A pair closer than the
//! cell's `clearance` refuses the plan, naming both arms (or the arm and the obstacle), both
//! links, the time and the distance; otherwise each pair's least distance over the plan goes to
//! `summary.json`.
//!
//! Exact distances are only computed where they can matter: two bodies whose bounding spheres
//! are further apart than the pair's least distance so far cannot lower it.

use armada_kinematics::{Body, distance};
use nalgebra::Isometry3;

use crate::MotionError;
use crate::cell::Cell;
use crate::error::Contact;

/// The least distance between an arm's bodies and another arm's (or an obstacle's) over a plan.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PairClearance {
    /// The arm.
    pub a: String,
    /// The other arm, or the obstacle.
    pub b: String,
    /// Their least distance, m.
    pub min_distance: f64,
    /// The phase time it occurs, s.
    pub t: f64,
    /// The link of `a` and the link of `b` (the obstacle's id for an obstacle) it occurs
    /// between.
    pub links: [String; 2],
}

/// The running check over a plan's samples.
#[derive(Debug, Clone)]
pub struct Clearance {
    /// Every part's bodies in the world at the current sample: the arms, then the obstacles.
    world: Vec<Vec<Isometry3<f64>>>,
    /// Scratch for one arm's bodies in its base.
    scratch: Vec<Isometry3<f64>>,
    /// Each part's bodies' bounding radii.
    radii: Vec<Vec<f64>>,
    /// Pairs of parts with bodies on both sides (the first an arm; an arm with itself for
    /// self-collision), and the least distance found so far.
    pairs: Vec<Pair>,
}

#[derive(Debug, Clone)]
struct Pair {
    i: usize,
    j: usize,
    /// Body pairs not measured (`allow`), row-major over (body of i, body of j).
    allowed: Vec<bool>,
    min: f64,
    t: f64,
    bodies: (usize, usize),
}

/// The bodies of part `p` of `cell` (arms first, then obstacles).
fn bodies(cell: &Cell, p: usize) -> &[Body] {
    let n = cell.arms.len();
    if p < n {
        cell.arms[p].collision.bodies()
    } else {
        std::slice::from_ref(&cell.obstacles[p - n].body)
    }
}

/// Part `p`'s name, and body `b`'s name as `allow` spells it.
fn names(cell: &Cell, p: usize, b: usize) -> (String, String) {
    let n = cell.arms.len();
    if p < n {
        let arm = cell.arms[p].id.to_string();
        let link = &bodies(cell, p)[b].link;
        (arm.clone(), format!("{arm}:{link}"))
    } else {
        let id = cell.obstacles[p - n].id.clone();
        (id.clone(), id)
    }
}

/// The body pairs of arm `i` with itself not to measure: besides `allowed`, each pair once
/// (x < y), bodies on the same or neighbouring frames, and bodies that overlap (touch) at the
/// arm's home pose.
fn own(cell: &Cell, i: usize, mut allowed: Vec<bool>) -> Vec<bool> {
    let arm = &cell.arms[i];
    let b = arm.collision.bodies();
    let mut home = Vec::new();
    arm.collision.poses(arm.chain(), &arm.home, &mut home);
    for x in 0..b.len() {
        for y in 0..b.len() {
            let skip = y <= x
                || b[x].frame.abs_diff(b[y].frame) <= 1
                || distance(&b[x], &home[x], &b[y], &home[y]) <= 0.0;
            if skip {
                allowed[x * b.len() + y] = true;
            }
        }
    }
    allowed
}

/// The body pairs of parts `i` and `j` the cell `allow`s, row-major over (body of i, body of j).
fn allowed(cell: &Cell, i: usize, j: usize) -> Vec<bool> {
    let (bi, bj) = (bodies(cell, i).len(), bodies(cell, j).len());
    let mut out = vec![false; bi * bj];
    for x in 0..bi {
        let (_, nx) = names(cell, i, x);
        for y in 0..bj {
            let (_, ny) = names(cell, j, y);
            out[x * bj + y] = cell
                .allow
                .iter()
                .any(|[u, v]| (*u == nx && *v == ny) || (*u == ny && *v == nx));
        }
    }
    out
}

/// Places `arm`'s bodies in the world at joints `q` into `world` (`scratch`: their poses in
/// the arm's base).
fn place(
    arm: &crate::cell::Arm,
    q: &[f64],
    scratch: &mut Vec<Isometry3<f64>>,
    world: &mut Vec<Isometry3<f64>>,
) {
    arm.collision.poses(arm.chain(), q, scratch);
    world.clear();
    world.extend(scratch.iter().map(|x| arm.base * x));
}

/// Each body's bounding radius, by part.
fn radii(cell: &Cell, parts: usize) -> Vec<Vec<f64>> {
    (0..parts)
        .map(|p| {
            bodies(cell, p)
                .iter()
                .map(|b| b.shape.bounding_radius())
                .collect()
        })
        .collect()
}

impl Clearance {
    /// The check for `cell` (arms without collision bodies take no part).
    pub fn new(cell: &Cell) -> Clearance {
        let n = cell.arms.len();
        let parts = n + cell.obstacles.len();
        let has = |p: usize| !bodies(cell, p).is_empty();
        let allowed = |i: usize, j: usize| allowed(cell, i, j);
        // `clearance = 0` turns the check off.
        let checked = cell.clearance > 0.0;
        let pairs = (0..n)
            .flat_map(|i| (i..parts).map(move |j| (i, j)))
            .filter(|&(i, j)| checked && has(i) && has(j))
            .map(|(i, j)| Pair {
                i,
                j,
                allowed: if i == j {
                    own(cell, i, allowed(i, i))
                } else {
                    allowed(i, j)
                },
                min: f64::INFINITY,
                t: 0.0,
                bodies: (0, 0),
            })
            .collect();
        let mut world = vec![Vec::new(); parts];
        for (k, o) in cell.obstacles.iter().enumerate() {
            world[n + k] = vec![o.body.origin];
        }
        Clearance {
            world,
            scratch: Vec::new(),
            radii: radii(cell, parts),
            pairs,
        }
    }

    /// Takes the sample at phase time `t` with every arm at `joints(i)`; fails on the first
    /// pair closer than the cell's clearance.
    pub fn step<'q>(
        &mut self,
        cell: &Cell,
        t: f64,
        joints: impl Fn(usize) -> &'q [f64],
    ) -> Result<(), MotionError> {
        if self.pairs.is_empty() {
            return Ok(());
        }
        self.place_all(cell, joints);
        for p in &mut self.pairs {
            let (bi, bj) = (bodies(cell, p.i), bodies(cell, p.j));
            for (x, (bx, px)) in bi.iter().zip(&self.world[p.i]).enumerate() {
                for (y, (by, py)) in bj.iter().zip(&self.world[p.j]).enumerate() {
                    if p.allowed[x * bj.len() + y] {
                        continue;
                    }
                    let centres = (px.translation.vector - py.translation.vector).norm();
                    if centres - self.radii[p.i][x] - self.radii[p.j][y] >= p.min {
                        continue;
                    }
                    let d = distance(bx, px, by, py);
                    if d < p.min {
                        p.min = d;
                        p.t = t;
                        p.bodies = (x, y);
                    }
                }
            }
            if p.min < cell.clearance {
                let (x, y) = p.bodies;
                let obstacle = p.j >= cell.arms.len();
                let (b, _) = names(cell, p.j, y);
                return Err(MotionError::Clearance(Box::new(Contact {
                    a: cell.arms[p.i].id.to_string(),
                    link_a: bi[x].link.clone(),
                    b,
                    link_b: bj[y].link.clone(),
                    obstacle,
                    time: p.t,
                    distance: p.min,
                    clearance: cell.clearance,
                })));
            }
        }
        Ok(())
    }

    /// Places every arm's bodies in the world at `joints(i)`.
    fn place_all<'q>(&mut self, cell: &Cell, joints: impl Fn(usize) -> &'q [f64]) {
        for (i, arm) in cell.arms.iter().enumerate() {
            if !arm.collision.is_empty() {
                place(arm, joints(i), &mut self.scratch, &mut self.world[i]);
            }
        }
    }

    /// Each checked pair's least distance so far.
    pub fn summary(&self, cell: &Cell) -> Vec<PairClearance> {
        self.pairs
            .iter()
            .filter(|p| p.min.is_finite())
            .map(|p| PairClearance {
                a: cell.arms[p.i].id.to_string(),
                b: names(cell, p.j, p.bodies.1).0,
                min_distance: p.min,
                t: p.t,
                links: [
                    bodies(cell, p.i)[p.bodies.0].link.clone(),
                    bodies(cell, p.j)[p.bodies.1].link.clone(),
                ],
            })
            .collect()
    }
}

/// The nearest approach [`Proximity::nearest`] found: one of this arm's links and another
/// arm's link (or an obstacle), and their distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Near {
    /// The other arm's id, or the obstacle's.
    pub other: String,
    /// Whether `other` is an obstacle.
    pub obstacle: bool,
    /// This arm's link.
    pub link: String,
    /// The other's link (the obstacle's id for an obstacle).
    pub other_link: String,
    /// Their distance, m.
    pub distance: f64,
}

/// The run-time question of one arm: is any of its bodies, at the joints it has or is about to
/// have, within a distance of another arm's bodies (at that arm's joints) or of an obstacle?
/// Self-collision and the other arms' pairs among themselves are left to preflight. Pairs
/// whose bounding spheres are further apart than the distance asked about are not measured.
#[derive(Debug, Clone)]
pub struct Proximity {
    /// This arm's index.
    me: usize,
    /// The other parts with bodies (arms, then obstacles, by part index), with the body
    /// pairs `allow`ed against this arm's.
    others: Vec<(usize, Vec<bool>)>,
    /// Every part's bodies in the world, as last placed.
    world: Vec<Vec<Isometry3<f64>>>,
    /// Scratch for one arm's bodies in its base.
    scratch: Vec<Isometry3<f64>>,
    /// Each part's bodies' bounding radii.
    radii: Vec<Vec<f64>>,
}

impl Proximity {
    /// The check of arm `me` of `cell` (empty when the arm has no bodies, nothing else has, or
    /// the cell's `clearance` is 0). Parts that can never come within the cell's `slowdown`
    /// (nor `clearance`) of this arm are left out: an arm whose base stands farther from this
    /// arm's than the two reaches together ([`armada_kinematics::CollisionModel::reach`]), an
    /// obstacle farther than this arm's reach and its own bounding radius.
    pub fn new(cell: &Cell, me: usize) -> Proximity {
        let n = cell.arms.len();
        let parts = n + cell.obstacles.len();
        let on = cell.clearance > 0.0 && !bodies(cell, me).is_empty();
        let margin = cell.slowdown.max(cell.clearance);
        let reach = |i: usize| cell.arms[i].collision.reach(cell.arms[i].chain());
        let mine = cell.arms[me].base.translation.vector;
        let within_reach = |p: usize| {
            let (centre, extent) = if p < n {
                (cell.arms[p].base.translation.vector, reach(p))
            } else {
                let o = &cell.obstacles[p - n].body;
                (o.origin.translation.vector, o.shape.bounding_radius())
            };
            (centre - mine).norm() <= reach(me) + extent + margin
        };
        let others = (0..parts)
            .filter(|&p| on && p != me && !bodies(cell, p).is_empty() && within_reach(p))
            .map(|p| (p, allowed(cell, me, p)))
            .collect();
        let mut world = vec![Vec::new(); parts];
        for (k, o) in cell.obstacles.iter().enumerate() {
            world[n + k] = vec![o.body.origin];
        }
        Proximity {
            me,
            others,
            world,
            scratch: Vec::new(),
            radii: radii(cell, parts),
        }
    }

    /// Whether there is nothing to check.
    pub fn is_empty(&self) -> bool {
        self.others.is_empty()
    }

    /// The other arms (indices into the cell's arms) this check needs the joints of.
    pub fn arms(&self, cell: &Cell) -> impl Iterator<Item = usize> + '_ {
        let n = cell.arms.len();
        self.others.iter().map(|(p, _)| *p).filter(move |p| *p < n)
    }

    /// The nearest approach closer than `within` (m) of this arm at joints `mine` to every other
    /// arm at `peers(i)` (`None`: where it is is not known; it is skipped) and every obstacle;
    /// `None` if nothing comes that close.
    pub fn nearest<'q>(
        &mut self,
        cell: &Cell,
        mine: &[f64],
        within: f64,
        peers: impl Fn(usize) -> Option<&'q [f64]>,
    ) -> Option<Near> {
        if self.others.is_empty() {
            return None;
        }
        let n = cell.arms.len();
        place(
            &cell.arms[self.me],
            mine,
            &mut self.scratch,
            &mut self.world[self.me],
        );
        let mut best: Option<(f64, usize, usize, usize)> = None;
        for (p, allowed) in &self.others {
            let p = *p;
            if p < n {
                let Some(q) = peers(p) else {
                    continue;
                };
                place(&cell.arms[p], q, &mut self.scratch, &mut self.world[p]);
            }
            let (bm, bp) = (bodies(cell, self.me), bodies(cell, p));
            for (x, (bx, px)) in bm.iter().zip(&self.world[self.me]).enumerate() {
                for (y, (by, py)) in bp.iter().zip(&self.world[p]).enumerate() {
                    if allowed[x * bp.len() + y] {
                        continue;
                    }
                    let limit = best.map_or(within, |b| b.0.min(within));
                    let centres = (px.translation.vector - py.translation.vector).norm();
                    if centres - self.radii[self.me][x] - self.radii[p][y] >= limit {
                        continue;
                    }
                    let d = distance(bx, px, by, py);
                    if d < limit {
                        best = Some((d, p, x, y));
                    }
                }
            }
        }
        let (distance, p, x, y) = best?;
        Some(Near {
            other: names(cell, p, y).0,
            obstacle: p >= n,
            link: bodies(cell, self.me)[x].link.clone(),
            other_link: bodies(cell, p)[y].link.clone(),
            distance,
        })
    }
}

/// One checked pair's distance over a plan (for its figure).
#[derive(Debug, Clone, PartialEq)]
pub struct PairSeries {
    /// The arm.
    pub a: String,
    /// The other arm (the same arm: self-collision), or the obstacle.
    pub b: String,
    /// (phase time s, least distance between their bodies m), at most the points asked for.
    pub points: Vec<(f64, f64)>,
}

impl Clearance {
    /// Every checked pair's least distance at one sample, every arm at `joints(i)`, in pair
    /// order (exact: only bodies whose bounding spheres are further apart than the pair's least
    /// distance at this sample so far are skipped).
    pub fn distances<'q>(&mut self, cell: &Cell, joints: impl Fn(usize) -> &'q [f64]) -> Vec<f64> {
        self.place_all(cell, joints);
        self.pairs
            .iter()
            .map(|p| {
                let (bi, bj) = (bodies(cell, p.i), bodies(cell, p.j));
                let mut least = f64::INFINITY;
                for (x, (bx, px)) in bi.iter().zip(&self.world[p.i]).enumerate() {
                    for (y, (by, py)) in bj.iter().zip(&self.world[p.j]).enumerate() {
                        if p.allowed[x * bj.len() + y] {
                            continue;
                        }
                        let centres = (px.translation.vector - py.translation.vector).norm();
                        if centres - self.radii[p.i][x] - self.radii[p.j][y] >= least {
                            continue;
                        }
                        least = least.min(distance(bx, px, by, py));
                    }
                }
                least
            })
            .collect()
    }
}

/// Every checked pair's least distance over `plan` of `cell`, at most `points` samples of it
/// (evenly spaced, the first and last included), for the clearance figure. Empty when the
/// cell's check is off or no two parts have bodies.
pub fn series(cell: &Cell, plan: &crate::plan::Plan, points: usize) -> Vec<PairSeries> {
    let mut check = Clearance::new(cell);
    if check.pairs.is_empty() || plan.times.is_empty() {
        return Vec::new();
    }
    let mut out: Vec<PairSeries> = check
        .pairs
        .iter()
        .map(|p| PairSeries {
            a: cell.arms[p.i].id.to_string(),
            b: names(cell, p.j, 0).0,
            points: Vec::new(),
        })
        .collect();
    let n = plan.times.len();
    let stride = n.div_ceil(points.max(2) - 1).max(1);
    let mut ks: Vec<usize> = (0..n).step_by(stride).collect();
    if ks.last() != Some(&(n - 1)) {
        ks.push(n - 1);
    }
    for k in ks {
        let d = check.distances(cell, |i| plan.arms[i].joints[k].as_slice());
        for (s, d) in out.iter_mut().zip(d) {
            if d.is_finite() {
                s.points.push((plan.times[k], d));
            }
        }
    }
    out
}
