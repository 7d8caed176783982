//! The exact check: a joint trajectory against the world's exact obstacle geometry (parry).
//!
//! [`exact_check_reference`] defines the result: an adaptive sampler that queries every moving
//! primitive against every obstacle at every sample. [`exact_check`] returns the same report
//! (same samples, same contacts, the same least clearance to 1e-9 m) with far fewer exact
//! queries:
//!
//! - *Broad phase*: each primitive is covered by balls (each also holding a ball inside the
//!   primitive) and each obstacle prepared for closed-form point distances ([`crate::bounds`]);
//!   the balls are placed by a matrix forward kinematics ([`wismo_robot::LinkChain`]) and
//!   tested four at a time in SIMD lanes. A pair whose lower bound clears the threshold needs
//!   no parry query.
//! - *Conservative advancement*: a pair's bound, once computed, stays valid along the trajectory
//!   less the most any point of the primitive can have moved since (its per-axis levers times the
//!   joint travel), so a pair is looked at again only when that swept bound could fall below the
//!   threshold; stretches of the motion far from everything cost no forward kinematics at all.
//! - *Threshold*: the sampler's decisions depend on a clearance only through whether it is at
//!   least `LEVER_M · max_step_rad` (then the step is the cap), whether it is `≤ 0` (a contact),
//!   the continuity test and the least clearance. A sample whose lower bound is below the cap
//!   clearance gets its exact clearance at once (pairs queried in the order of their bounds,
//!   pruned once a bound exceeds the smallest exact distance found at that sample).
//! - *The least clearance, decided last*: the inner balls give upper bounds on the true
//!   distance, so the least clearance of the motion is known to lie below the least upper
//!   bound seen. During the walk a sample whose lower bound is below that is only noted; after
//!   it, the noted samples are settled in the order of their lower bounds until a bound reaches
//!   the least exact clearance found: typically a handful of samples, where a single pass would
//!   query every sample on the way down to the minimum. That the minimum found is below the
//!   least upper bound is checked (parry's distance can exceed the true distance by its
//!   tolerance only); if not, the walk is repeated without upper bounds.
//!
//! Parry is always asked with the poses of [`Robot::link_poses`], as the reference does, so the
//! exact values are the reference's to the bit; the fast kinematics only feed bounds, whose
//! margin covers their rounding.

use wismo_robot::{Iso3, Joints, Robot};

use crate::bounds::{
    BOUND_MARGIN_M, ObstacleBound, RobotBounds, UPPER_ABS_M, UPPER_REL, shape_distance,
};
use crate::motion::JointTrajectory;
use crate::obstacle::ExactObstacle;
use crate::robot_arm::link_segments;

/// The sampler's bound on any arm point's distance from any joint axis, metres (its step rule).
pub(crate) const LEVER_M: f64 = 2.5;

/// One contact found by the exact check.
#[derive(Clone, Debug, PartialEq)]
pub struct ExactHit {
    /// Path parameter (index into the trajectory samples, fractional).
    pub at_sample: f64,
    /// Robot link name.
    pub link: String,
    /// Obstacle name.
    pub obstacle: String,
}

/// Result of [`exact_check`].
#[derive(Clone, Debug, PartialEq)]
pub struct ExactReport {
    /// Configurations tested.
    pub configurations: usize,
    /// Contacts (empty = collision-free).
    pub hits: Vec<ExactHit>,
    /// Smallest distance between any moving link and any obstacle, metres.
    pub min_clearance_m: f64,
    /// Whether the motion *between* the tested configurations is proven free as well: each step
    /// moves no arm point farther than the clearance at its ends allows.
    pub continuous: bool,
}

impl ExactReport {
    /// Whether the trajectory is collision-free (at the tested configurations and in between).
    pub fn is_free(&self) -> bool {
        self.hits.is_empty() && self.continuous
    }
}

/// Work counters of one [`exact_check_with_stats`] run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct ExactStats {
    /// Configurations whose forward kinematics were computed (some primitive came near).
    pub placed: usize,
    /// Primitive–obstacle pairs whose ball bounds were computed.
    pub bounded_pairs: usize,
    /// Exact parry distance queries.
    pub exact_queries: usize,
    /// Configurations placed with the reference forward kinematics for parry's queries.
    pub exact_placements: usize,
    /// Samples whose least clearance was decided after the walk (their lower bound was below
    /// the least clearance the motion could have).
    pub revisited: usize,
    /// Walks repeated without upper bounds (their promise was not kept; expected 0).
    pub rewalks: usize,
}

/// Checks every configuration along the trajectory's joint path against `obstacles`: the report
/// of [`exact_check_reference`] (same configurations, contacts and continuity verdict, the same
/// least clearance to 1e-9 m), computed with a broad phase, conservative advancement and the
/// least clearance decided after the walk, so that only pairs near contact or at the least
/// clearance are queried exactly (see the module documentation).
///
/// Links that no arm axis moves (the pedestal) are not checked: they are the robot's own static
/// body. Steps adapt to clearance: with `d` the clearance at a configuration and a lever of 2.5 m
/// bounding any arm point's distance from any joint axis, a step of `Σ|Δq| ≤ d / 2.5` moves no
/// point by more than `d`, so the motion between two configurations with clearances `d_a`, `d_b`
/// is free when the step's displacement bound is below `d_a + d_b`. Steps never exceed
/// `max_step_rad` either. `min_clearance_m` is the least clearance over the tested configurations.
pub fn exact_check(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    traj: &JointTrajectory,
    max_step_rad: f64,
) -> ExactReport {
    exact_check_with_stats(robot, gripper_width_m, obstacles, traj, max_step_rad).0
}

/// [`exact_check`] with its work counters.
pub fn exact_check_with_stats(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    traj: &JointTrajectory,
    max_step_rad: f64,
) -> (ExactReport, ExactStats) {
    let mut walk = Walk::new(robot, gripper_width_m, obstacles, max_step_rad, true);
    let report = walk.run(traj, max_step_rad);
    if let Some(report) = report {
        return (report, walk.stats);
    }
    // The upper bounds promised a least clearance the samples did not deliver (not expected:
    // they bound the true distance, which parry's is within its tolerance of). Walk again
    // without them, deciding the least clearance from exact values alone.
    let mut stats = walk.stats;
    let mut walk = Walk::new(robot, gripper_width_m, obstacles, max_step_rad, false);
    let report = walk
        .run(traj, max_step_rad)
        .unwrap_or_else(|| unreachable!("a walk without upper bounds always settles"));
    stats.placed += walk.stats.placed;
    stats.bounded_pairs += walk.stats.bounded_pairs;
    stats.exact_queries += walk.stats.exact_queries;
    stats.revisited += walk.stats.revisited;
    stats.exact_placements += walk.stats.exact_placements;
    stats.rewalks += 1;
    (report, stats)
}

/// A sample's clearance: exact (parry's), or only known to be at least a bound.
#[derive(Clone, Copy, Debug)]
enum Clearance {
    Exact(f64),
    AtLeast(f64),
}

impl Clearance {
    fn value(self) -> f64 {
        match self {
            Clearance::Exact(d) | Clearance::AtLeast(d) => d,
        }
    }
}

/// How far below the least clearance found a deferred sample's clearance may lie and still not
/// be queried, metres: the reported least clearance is the reference's to this.
const TIE_M: f64 = 1e-9;

/// A sample whose least clearance is still open: its lower bound and configuration.
#[derive(Clone, Copy, Debug)]
struct Deferred {
    lower_m: f64,
    q: Joints,
}

/// The state of one [`exact_check`] run.
struct Walk<'a> {
    robot: &'a Robot,
    gripper_width_m: f64,
    obstacles: &'a [ExactObstacle],
    robot_bounds: RobotBounds,
    obstacle_bounds: Vec<ObstacleBound>,
    /// Clearance at or above which the sampler's step is its cap, with a relative margin so a
    /// bound at this value certainly passes the sampler's own test.
    cap_clearance_m: f64,
    /// Per pair (`collider * obstacles + obstacle`): a lower bound on its distance at the sample
    /// where it was computed, plus the collider's lever-weighted joint travel up to there; less
    /// the travel now, a lower bound now.
    held_m: Vec<f64>,
    /// Per collider: the least `held_m` over its pairs.
    floor_m: Vec<f64>,
    /// Joint travel along the samples so far, per axis, radians.
    travel_rad: [f64; 6],
    last_q: Option<Joints>,
    /// Least exact clearance found so far.
    best_m: f64,
    /// Least upper bound on some sample's clearance found so far, widened by parry's tolerance
    /// (`+∞` when upper bounds are not used).
    upper_m: f64,
    use_upper: bool,
    /// Samples whose clearance may be below the least clearance, decided after the walk.
    deferred: Vec<Deferred>,
    hits: Vec<ExactHit>,
    stats: ExactStats,
    // Scratch for the placed configuration `placed_q` (placement number `placement`).
    placement: u64,
    placed_q: Joints,
    /// World frames of the links (fast forward kinematics).
    frames: Vec<wismo_robot::RigidMat>,
    /// Per collider: its balls' centres in the world, valid when `balls_at` is `placement`.
    balls_world: Vec<Vec<crate::bounds::Points4>>,
    balls_at: Vec<u64>,
    /// The reference forward kinematics (what parry is queried with), valid at `poses_at`.
    poses: Vec<Iso3>,
    poses_at: u64,
    /// Per pair: the placement its `held_m` was computed at.
    fresh_at: Vec<u64>,
    order: Vec<(f64, usize)>,
    touching: Vec<usize>,
}

impl<'a> Walk<'a> {
    fn new(
        robot: &'a Robot,
        gripper_width_m: f64,
        obstacles: &'a [ExactObstacle],
        max_step_rad: f64,
        use_upper: bool,
    ) -> Self {
        let robot_bounds = RobotBounds::new(robot, gripper_width_m);
        let obstacle_bounds: Vec<ObstacleBound> =
            obstacles.iter().map(ObstacleBound::new).collect();
        let nc = robot_bounds.colliders.len();
        let pairs = nc * obstacles.len();
        let n_links = robot_bounds.chain.len();
        let balls_world = robot_bounds
            .colliders
            .iter()
            .map(|c| c.balls.centres.clone())
            .collect();
        Self {
            robot,
            gripper_width_m,
            obstacles,
            robot_bounds,
            obstacle_bounds,
            cap_clearance_m: LEVER_M * max_step_rad * (1.0 + 1e-9) + 1e-12,
            held_m: vec![f64::NEG_INFINITY; pairs],
            floor_m: vec![f64::NEG_INFINITY; nc],
            travel_rad: [0.0; 6],
            last_q: None,
            best_m: f64::INFINITY,
            upper_m: f64::INFINITY,
            use_upper,
            deferred: Vec::new(),
            hits: Vec::new(),
            stats: ExactStats::default(),
            placement: 0,
            placed_q: [f64::NAN; 6],
            frames: vec![wismo_robot::RigidMat::IDENTITY; n_links],
            balls_world,
            balls_at: vec![0; nc],
            poses: Vec::new(),
            poses_at: 0,
            fresh_at: vec![0; pairs],
            order: Vec::with_capacity(pairs),
            touching: Vec::new(),
        }
    }

    /// The walk's report, or `None` if the upper bounds promised a least clearance that the
    /// deferred samples did not reach (then walk again without them).
    fn run(&mut self, traj: &JointTrajectory, max_step_rad: f64) -> Option<ExactReport> {
        let qs = &traj.q_rad;
        let mut configurations = 0;
        let mut continuous = true;
        if qs.is_empty() {
            return Some(ExactReport {
                configurations,
                hits: Vec::new(),
                min_clearance_m: f64::INFINITY,
                continuous,
            });
        }
        let mut prev_q = qs[0];
        let mut prev = self.sample(&prev_q, 0.0);
        configurations += 1;
        for i in 0..qs.len().saturating_sub(1) {
            let (qa, qb) = (qs[i], qs[i + 1]);
            let total: f64 = (0..6).map(|j| (qb[j] - qa[j]).abs()).sum();
            let mut s = 0.0;
            while s < 1.0 {
                // The sampler's step: only whether the clearance reaches the cap matters, unless
                // it is below the cap (then the clearance is exact already).
                let capped = match prev {
                    Clearance::AtLeast(l) if l > 0.0 && l / LEVER_M >= max_step_rad => max_step_rad,
                    _ => {
                        let d_prev = self.exact_value(&mut prev, &prev_q);
                        let room = if d_prev > 0.0 { d_prev / LEVER_M } else { 1e-4 };
                        room.min(max_step_rad)
                    }
                };
                let ds = if total > 0.0 {
                    (capped / total).max(1e-4)
                } else {
                    1.0
                };
                let s_next = (s + ds).min(1.0);
                let q: Joints = std::array::from_fn(|j| qa[j] + s_next * (qb[j] - qa[j]));
                let mut d = self.sample(&q, i as f64 + s_next);
                configurations += 1;
                let moved = (s_next - s) * total * LEVER_M;
                let room = |a: Clearance, b: Clearance| a.value().max(0.0) + b.value().max(0.0);
                if moved >= room(prev, d) {
                    self.exact_value(&mut prev, &prev_q);
                    self.exact_value(&mut d, &q);
                    if moved >= room(prev, d) {
                        continuous = false;
                    }
                }
                prev = d;
                prev_q = q;
                s = s_next;
            }
        }
        self.settle_deferred();
        if self.best_m > self.upper_m {
            return None;
        }
        Some(ExactReport {
            configurations,
            hits: std::mem::take(&mut self.hits),
            min_clearance_m: self.best_m,
            continuous,
        })
    }

    /// The clearance below which a pair's bound is looked at again: the cap clearance, or the
    /// least clearance the motion may have, whichever is larger.
    fn threshold_m(&self) -> f64 {
        self.cap_clearance_m.max(self.best_m.min(self.upper_m))
    }

    /// The lever-weighted joint travel of collider `c` so far, metres.
    fn swept_m(&self, c: usize) -> f64 {
        let lever = &self.robot_bounds.colliders[c].lever_m;
        let t = &self.travel_rad;
        lever[0] * t[0]
            + lever[1] * t[1]
            + lever[2] * t[2]
            + lever[3] * t[3]
            + lever[4] * t[4]
            + lever[5] * t[5]
    }

    /// Places the links at `q` (fast forward kinematics); balls and the reference poses follow
    /// on demand.
    fn place(&mut self, q: &Joints) {
        self.stats.placed += 1;
        self.placement += 1;
        self.placed_q = *q;
        self.robot_bounds
            .chain
            .world_from_links(q, self.gripper_width_m, &mut self.frames);
    }

    /// Lower and upper bounds on pair (`c`, `o`) at the placed configuration, the lower one with
    /// the margin: the enclosing ball's alone when that already reaches `threshold_m` (then no
    /// upper bound), else the ball cover's.
    fn fresh_bound(&mut self, c: usize, o: usize, threshold_m: f64) -> (f64, f64) {
        let ob = &self.obstacle_bounds[o];
        if !ob.supported {
            return (f64::NEG_INFINITY, f64::INFINITY);
        }
        self.stats.bounded_pairs += 1;
        let cb = &self.robot_bounds.colliders[c];
        let frame = &self.frames[cb.link];
        let coarse = ob.ball_distance(&frame.apply_point(&cb.centre_in_link), cb.radius_m);
        if coarse >= threshold_m {
            return (coarse, f64::INFINITY);
        }
        if self.balls_at[c] != self.placement {
            self.balls_at[c] = self.placement;
            for (w, local) in self.balls_world[c].iter_mut().zip(&cb.balls.centres) {
                *w = local.transformed(frame);
            }
        }
        let (mut lower, mut upper) = ob.cover_bounds(&self.balls_world[c], &cb.balls);
        if lower < threshold_m {
            // A box or cylinder obstacle: its axes bound a primitive lying along them far more
            // tightly than the balls.
            if let Some((l, u)) =
                ob.axis_bounds_world(&cb.shape, &frame.compose(&cb.link_from_shape_mat))
            {
                lower = lower.max(l);
                upper = upper.min(u);
            }
        }
        (lower.max(coarse), upper)
    }

    /// Notes an upper bound on the true distance of some pair at a sample.
    fn note_upper(&mut self, upper_m: f64) {
        if self.use_upper && upper_m.is_finite() {
            self.upper_m = self.upper_m.min(upper_m * (1.0 + UPPER_REL) + UPPER_ABS_M);
        }
    }

    /// Parry's distance for pair (`c`, `o`) at the placed configuration, as the reference computes
    /// it (the same poses, from the reference forward kinematics; an unsupported pair counts as
    /// touching).
    fn exact_distance(&mut self, c: usize, o: usize) -> f64 {
        self.stats.exact_queries += 1;
        if self.poses_at != self.placement {
            self.poses_at = self.placement;
            self.stats.exact_placements += 1;
            self.poses = self.robot.link_poses(&self.placed_q, self.gripper_width_m);
        }
        let cb = &self.robot_bounds.colliders[c];
        let ob = &self.obstacles[o];
        let pose = self.poses[cb.link] * cb.link_from_shape * cb.shape_from_parry;
        shape_distance(&pose, &cb.parry, &ob.world_from_shape, &ob.shape)
    }

    /// The clearance at the next sample `q` (path parameter `at`), recording its contacts.
    fn sample(&mut self, q: &Joints, at: f64) -> Clearance {
        if let Some(prev) = self.last_q {
            for j in 0..6 {
                self.travel_rad[j] += (q[j] - prev[j]).abs();
            }
        }
        self.last_q = Some(*q);
        let n_obs = self.obstacles.len();
        let mut threshold_m = self.threshold_m();
        let mut placed = false;
        let mut lower_m = f64::INFINITY;
        for c in 0..self.robot_bounds.colliders.len() {
            let swept = self.swept_m(c);
            if self.floor_m[c] - swept >= threshold_m {
                lower_m = lower_m.min(self.floor_m[c] - swept);
                continue;
            }
            if !placed {
                self.place(q);
                placed = true;
            }
            let mut floor = f64::INFINITY;
            for o in 0..n_obs {
                let p = c * n_obs + o;
                let mut b = self.held_m[p] - swept;
                if b < threshold_m {
                    let (lower, upper) = self.fresh_bound(c, o, threshold_m);
                    b = b.max(lower);
                    self.held_m[p] = b + swept;
                    self.fresh_at[p] = self.placement;
                    self.note_upper(upper);
                    threshold_m = self.threshold_m();
                }
                lower_m = lower_m.min(b);
                floor = floor.min(self.held_m[p]);
            }
            self.floor_m[c] = floor;
        }
        if lower_m < self.cap_clearance_m {
            // The step (or a contact) depends on the exact value: find it now.
            return Clearance::Exact(self.exact_here(at));
        }
        if lower_m < self.best_m.min(self.upper_m) {
            self.deferred.push(Deferred { lower_m, q: *q });
        }
        Clearance::AtLeast(lower_m)
    }

    /// The exact clearance at the sample just placed by [`Walk::sample`] (path parameter `at`),
    /// recording its contacts: pairs in the order of their bounds, each bound made fresh before
    /// parry is asked, until a bound exceeds the least distance found.
    fn exact_here(&mut self, at: f64) -> f64 {
        let n_obs = self.obstacles.len();
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        for c in 0..self.robot_bounds.colliders.len() {
            let swept = self.swept_m(c);
            for o in 0..n_obs {
                let p = c * n_obs + o;
                order.push((self.held_m[p] - swept, p));
            }
        }
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut running = f64::INFINITY;
        let mut touching = std::mem::take(&mut self.touching);
        touching.clear();
        for &(b, p) in &order {
            if b >= running && b > 0.0 {
                break;
            }
            let (c, o) = (p / n_obs, p % n_obs);
            if self.fresh_at[p] != self.placement {
                let (lower, upper) = self.fresh_bound(c, o, f64::INFINITY);
                self.note_upper(upper);
                if lower >= running && lower > 0.0 {
                    continue;
                }
            }
            let d = self.exact_distance(c, o);
            if d <= 0.0 {
                touching.push(p);
            }
            running = running.min(d);
            // Parry's value is not advanced as a bound: for some pairs (box–box) it is the
            // distance between two points of the shapes, above the true distance, so it would
            // not bound a later sample's value. Only the ball bounds (below the true distance)
            // are carried along the motion.
        }
        touching.sort_unstable();
        for &p in &touching {
            let (c, o) = (p / n_obs, p % n_obs);
            self.hits.push(ExactHit {
                at_sample: at,
                link: self.robot.links()[self.robot_bounds.colliders[c].link]
                    .name
                    .clone(),
                obstacle: self.obstacles[o].name.clone(),
            });
        }
        self.order = order;
        self.touching = touching;
        self.best_m = self.best_m.min(running);
        running
    }

    /// The exact clearance at `q`, or a value at least `above_m` when the clearance is at least
    /// that: fresh bounds for every pair, parry in their order until a bound reaches the least
    /// distance found (or `above_m`). Leaves the advancement state alone: the sample may lie
    /// behind the current one.
    fn exact_at(&mut self, q: &Joints, above_m: f64) -> f64 {
        self.place(q);
        let n_obs = self.obstacles.len();
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        for c in 0..self.robot_bounds.colliders.len() {
            for o in 0..n_obs {
                let (lower, upper) = self.fresh_bound(c, o, above_m);
                self.note_upper(upper);
                order.push((lower, c * n_obs + o));
            }
        }
        order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut running = f64::INFINITY;
        for &(b, p) in &order {
            if b >= running.min(above_m) && b > 0.0 {
                break;
            }
            running = running.min(self.exact_distance(p / n_obs, p % n_obs));
        }
        self.order = order;
        if running < above_m {
            self.best_m = self.best_m.min(running);
        }
        running
    }

    /// Makes `clearance` (of the sample at `q`) exact and returns it.
    fn exact_value(&mut self, clearance: &mut Clearance, q: &Joints) -> f64 {
        if let Clearance::Exact(d) = *clearance {
            return d;
        }
        let d = self.exact_at(q, f64::INFINITY);
        *clearance = Clearance::Exact(d);
        d
    }

    /// Decides the least clearance among the deferred samples: in the order of their lower
    /// bounds, each one's exact clearance until a bound reaches the least clearance found.
    fn settle_deferred(&mut self) {
        let mut deferred = std::mem::take(&mut self.deferred);
        deferred.sort_unstable_by(|a, b| a.lower_m.total_cmp(&b.lower_m));
        for d in &deferred {
            // A sample whose bound (without the margin, below parry's value but for rounding)
            // is within `TIE_M` of the least clearance found cannot lower it by more than that:
            // long stretches at the same height over a table tie to the nanometre.
            if d.lower_m + BOUND_MARGIN_M >= self.best_m - TIE_M {
                break;
            }
            self.stats.revisited += 1;
            self.exact_at(&d.q, self.best_m);
        }
    }
}

/// The reference sampler: checks every configuration along the trajectory's joint path against
/// every obstacle with parry, exactly as [`exact_check`] defines its result (which must equal this
/// one's; the property tests compare the two).
///
///
/// Links that no arm axis moves (the pedestal) are not checked: they are the robot's own static
/// body. Steps adapt to clearance: with `d` the clearance at a configuration and `lever_m` a bound on
/// any arm point's distance from any joint axis, a step of `Σ|Δq| ≤ d / lever_m` moves no point by
/// more than `d`, so the motion between two configurations with clearances `d_a`, `d_b` is free when
/// the step's displacement bound is below `d_a + d_b`. Steps never exceed `max_step_rad` either.
pub fn exact_check_reference(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    traj: &JointTrajectory,
    max_step_rad: f64,
) -> ExactReport {
    reference_walk(
        robot,
        gripper_width_m,
        obstacles,
        traj,
        max_step_rad,
        &mut |_| {},
    )
}

/// [`exact_check_reference`] with the configurations it tested, in order (the ones
/// [`exact_check`] tests as well): what a replay with another collision library needs.
pub fn exact_check_reference_samples(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    traj: &JointTrajectory,
    max_step_rad: f64,
) -> (ExactReport, Vec<Joints>) {
    let mut samples = Vec::new();
    let report = reference_walk(
        robot,
        gripper_width_m,
        obstacles,
        traj,
        max_step_rad,
        &mut |q| samples.push(*q),
    );
    (report, samples)
}

fn reference_walk(
    robot: &Robot,
    gripper_width_m: f64,
    obstacles: &[ExactObstacle],
    traj: &JointTrajectory,
    max_step_rad: f64,
    on_sample: &mut dyn FnMut(&Joints),
) -> ExactReport {
    let seg = link_segments(robot);
    let lever_m = LEVER_M;
    let mut clearance = |q: &Joints, at: f64, hits: &mut Vec<ExactHit>| -> f64 {
        on_sample(q);
        let mut best = f64::INFINITY;
        for p in robot.placed_shapes(q, gripper_width_m) {
            if seg[p.link] == 0 {
                continue;
            }
            let (shape_from_parry, shape) = p.shape.to_parry();
            let pose = p.world_from_shape * shape_from_parry;
            for o in obstacles {
                let d = shape_distance(&pose, &shape, &o.world_from_shape, &o.shape);
                if d <= 0.0 {
                    hits.push(ExactHit {
                        at_sample: at,
                        link: robot.links()[p.link].name.clone(),
                        obstacle: o.name.clone(),
                    });
                }
                best = best.min(d);
            }
        }
        best
    };
    let mut hits = Vec::new();
    let mut configurations = 0;
    let mut min_clearance = f64::INFINITY;
    let mut continuous = true;
    let qs = &traj.q_rad;
    if qs.is_empty() {
        return ExactReport {
            configurations,
            hits,
            min_clearance_m: min_clearance,
            continuous,
        };
    }
    let mut d_prev = clearance(&qs[0], 0.0, &mut hits);
    configurations += 1;
    min_clearance = min_clearance.min(d_prev);
    for i in 0..qs.len().saturating_sub(1) {
        let (qa, qb) = (qs[i], qs[i + 1]);
        let total: f64 = (0..6).map(|j| (qb[j] - qa[j]).abs()).sum();
        let mut s = 0.0;
        while s < 1.0 {
            // Step so the displacement stays below the current clearance (or the cap).
            let room = if d_prev > 0.0 { d_prev / lever_m } else { 1e-4 };
            let ds = if total > 0.0 {
                (room.min(max_step_rad) / total).max(1e-4)
            } else {
                1.0
            };
            let s_next = (s + ds).min(1.0);
            let q: Joints = std::array::from_fn(|j| qa[j] + s_next * (qb[j] - qa[j]));
            let d = clearance(&q, i as f64 + s_next, &mut hits);
            configurations += 1;
            min_clearance = min_clearance.min(d);
            let moved = (s_next - s) * total * lever_m;
            if moved >= d_prev.max(0.0) + d.max(0.0) {
                continuous = false;
            }
            d_prev = d;
            s = s_next;
        }
    }
    ExactReport {
        configurations,
        hits,
        min_clearance_m: min_clearance,
        continuous,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use parry3d_f64::shape::SharedShape;

    /// The walk without upper bounds (what runs when their promise is not kept) gives the
    /// reference's report too, and so does the walk with them, without a second walk.
    #[test]
    fn walks_with_and_without_upper_bounds_give_the_reference_report() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../worlds/robots/manutec_r3.urdf");
        let robot = Robot::from_urdf_file(&path).expect("robot loads");
        let mut seed = 5u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let joints = robot.joints().to_vec();
        for case in 0..40 {
            let obstacles: Vec<ExactObstacle> = (0..4)
                .map(|i| {
                    let (r, phi, z) = (0.4 + rnd(), (rnd() - 0.5) * 6.0, rnd() * 1.6);
                    let size = [0.02 + 0.3 * rnd(), 0.02 + 0.3 * rnd(), 0.02 + 0.3 * rnd()];
                    ExactObstacle {
                        name: format!("o{i}"),
                        world_from_shape: Isometry3::from_parts(
                            Translation3::new(r * phi.cos(), r * phi.sin(), z),
                            UnitQuaternion::from_euler_angles(rnd() * 3.0, rnd() * 3.0, 0.0),
                        ),
                        shape: if i % 2 == 0 {
                            SharedShape::cuboid(size[0], size[1], size[2])
                        } else {
                            SharedShape::cylinder(size[2], size[0])
                        },
                    }
                })
                .collect();
            let q_at = |w: [f64; 6]| -> Joints {
                std::array::from_fn(|j| {
                    joints[j].lower_rad + w[j] * (joints[j].upper_rad - joints[j].lower_rad)
                })
            };
            let (a, b) = (
                q_at(std::array::from_fn(|_| 0.3 + 0.4 * rnd())),
                q_at(std::array::from_fn(|_| 0.3 + 0.4 * rnd())),
            );
            let mut traj = JointTrajectory::default();
            for i in 0..=20 {
                let s = f64::from(i) / 20.0;
                traj.t_s.push(0.01 * f64::from(i));
                traj.q_rad
                    .push(std::array::from_fn(|j| a[j] + s * (b[j] - a[j])));
                traj.wrist_m.push([0.0; 3]);
            }
            let width = rnd() * robot.gripper().max_width_m;
            let reference = exact_check_reference(&robot, width, &obstacles, &traj, 0.02);
            for use_upper in [false, true] {
                let mut walk = Walk::new(&robot, width, &obstacles, 0.02, use_upper);
                let report = walk
                    .run(&traj, 0.02)
                    .expect("the promise of the upper bounds is kept");
                let what = format!("case {case}, upper bounds {use_upper}");
                assert_eq!(report.configurations, reference.configurations, "{what}");
                assert_eq!(report.hits, reference.hits, "{what}");
                assert_eq!(report.continuous, reference.continuous, "{what}");
                let (x, y) = (report.min_clearance_m, reference.min_clearance_m);
                assert!(x == y || (x - y).abs() <= 1e-9, "{what}: {x} vs {y}");
            }
        }
    }
}
