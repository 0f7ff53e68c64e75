//! Crossings of the horizontal sampling plane z = z0 in both directions (docs/physics.md, sampling;
//! "velocity"): downward crossings (+1) and upward ones (−1), so that the outlet flux can be
//! counted net, down minus up (a sphere that bounces back above the plane and falls again is one
//! sphere through the outlet, not two).
//!
//! Within one velocity-Verlet step the engine moves a particle along the exact parabola
//!
//! ```text
//!     x(s) = x + v s + ½ a s²,   0 ≤ s ≤ dt,
//! ```
//!
//! with position `x`, velocity `v` and acceleration `a = F/m` all taken at the start of the step
//! (time `t`). The crossing instants are the roots s* of the quadratic
//! f(s) = z(s) − z0 = ½ a_z s² + v_z s + (z − z0): a downward crossing where f' = v_z + a_z s* < 0,
//! an upward one where f' > 0. The recorded position and velocity are x(s*), v(s*) = v + a s* of
//! the same parabola — so the record is exact for a ballistic particle and as accurate as the
//! integrator otherwise. Reference: Maza et al. 2013, "the mean vertical velocity … accounting
//! for all the particles that cross a plane defined by the bottom wall".
//!
//! # Convention (no double counting, no lost crossing)
//! A particle is *above* the plane when z > z0 and *at or below* it when z ≤ z0. A downward
//! crossing is a passage from above to at-or-below, an upward crossing a passage from
//! at-or-below to above. A step records the passages between its start state and its end state:
//! - above at the start, at or below at the end: one downward crossing, at the instant in
//!   (t, t + dt] where the particle reaches the plane;
//! - at or below at the start, above at the end: one upward crossing, at the instant in
//!   [t, t + dt) where it leaves the plane;
//! - on the same side at both ends: none, or two when the parabola's vertex lies inside the step
//!   on the other side (a dip below and back: down then up; a rise above and back: up then down).
//!
//! Every change of the "above" state is therefore attributed to exactly one step, and the net
//! count of a particle over consecutive steps is (above at the start) − (above at the end): a
//! sphere that falls through, bounces back up and falls through again counts +1 −1 +1 = 1. In
//! particular a particle reaching z = z0 exactly at the end of a step is counted (down) in that
//! step and not again in the next (which starts on the plane, i.e. not above); one that starts a
//! step exactly on the plane and rises is counted (up) at s = 0 of that step; a tangential touch
//! (f = f' = 0 inside the step) is not a crossing.
//!
//! A quadratic has at most two roots, so there are at most two crossings per particle per step,
//! returned in time order ([`StepCrossings`]). Whether a crossing lies in the step is decided from
//! the signs of f(0) and f(dt) (f(dt) evaluated as `dz + dt·(v_z + ½ a_z dt)`) and from the vertex,
//! not from the rounded roots, so a crossing near a step boundary is never lost or counted twice
//! because of rounding; the roots are then computed with the cancellation-free forms (downward
//! root `2C / (√D − B)` for B < 0, `−(B + √D) / 2A` otherwise; upward root `−2C / (B + √D)` for
//! B > 0, `(√D − B) / 2A` otherwise; A = ½a_z, B = v_z, C = z − z0, D = B² − 4AC), which also
//! cover a_z = 0, and rounded values just outside the step are brought back to its boundary.
//!
//! Units: SI throughout (m, m/s, m/s², s).

use crate::error::{check_finite, check_positive, element_error3, Result};

/// The horizontal sampling plane z = `z0` and the axis point (`cx`, `cy`) from which the radial
/// coordinate of a crossing is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutletPlane {
    z0: f64,
    cx: f64,
    cy: f64,
}

impl OutletPlane {
    /// `z0`: height of the plane (m); `cx`, `cy`: axis point (m). All must be finite.
    pub fn new(z0: f64, cx: f64, cy: f64) -> Result<Self> {
        Ok(Self {
            z0: check_finite("z0", z0, "m")?,
            cx: check_finite("cx", cx, "m")?,
            cy: check_finite("cy", cy, "m")?,
        })
    }
    /// Height of the plane (m).
    pub fn z0(&self) -> f64 {
        self.z0
    }
    /// Axis point (m).
    pub fn axis(&self) -> (f64, f64) {
        (self.cx, self.cy)
    }
}

/// One integration step: the half-open time interval (`start`, `start + dt`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    start: f64,
    dt: f64,
}

impl Step {
    /// `start`: time at the start of the step (s), finite; `dt`: step length (s), finite and > 0.
    pub fn new(start: f64, dt: f64) -> Result<Self> {
        Ok(Self {
            start: check_finite("start", start, "s")?,
            dt: check_positive("dt", dt, "s")?,
        })
    }
    /// Time at the start of the step (s).
    pub fn start(&self) -> f64 {
        self.start
    }
    /// Step length (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

/// Direction of a downward crossing (from above the plane to at or below it).
pub const DOWN: i8 = 1;
/// Direction of an upward crossing (from at or below the plane to above it).
pub const UP: i8 = -1;

/// A recorded crossing of the sampling plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Crossing instant (s).
    pub time: f64,
    /// Particle id, as given by the caller.
    pub id: u64,
    /// Position in the plane at the crossing instant (m).
    pub x: f64,
    /// Position in the plane at the crossing instant (m).
    pub y: f64,
    /// Distance from the axis point (cx, cy) at the crossing instant (m).
    pub r: f64,
    /// Velocity at the crossing instant (m/s).
    pub vx: f64,
    /// Velocity at the crossing instant (m/s).
    pub vy: f64,
    /// Vertical velocity at the crossing instant (m/s): negative (downwards) for a downward
    /// crossing, positive for an upward one, i.e. sign(vz) = −direction.
    pub vz: f64,
    /// [`DOWN`] (+1) for a downward crossing, [`UP`] (−1) for an upward one: the crossing's
    /// weight in a net count (down minus up).
    pub direction: i8,
}

impl Crossing {
    /// A crossing of particle 0 at `time` (s), on the x axis at distance `r` (m) from the axis,
    /// with vertical velocity `vz` (m/s) and `direction` ([`DOWN`] or [`UP`]), the other
    /// velocity components zero: the crossing the statistical tests and examples build.
    pub fn on_x_axis(time: f64, r: f64, vz: f64, direction: i8) -> Self {
        Crossing {
            time,
            id: 0,
            x: r,
            y: 0.0,
            r,
            vx: 0.0,
            vy: 0.0,
            vz,
            direction,
        }
    }
}

/// The crossings of one particle in one step, in time order: none, one, or two (a dip below the
/// plane and back, or a rise above it and back). Iterate over it, or take [`Self::as_slice`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepCrossings {
    len: usize,
    items: [Crossing; 2],
}

impl StepCrossings {
    const NONE: Crossing = Crossing {
        time: 0.0,
        id: 0,
        x: 0.0,
        y: 0.0,
        r: 0.0,
        vx: 0.0,
        vy: 0.0,
        vz: 0.0,
        direction: 0,
    };
    /// The crossings, in time order.
    pub fn as_slice(&self) -> &[Crossing] {
        &self.items[..self.len]
    }
    /// How many (0, 1 or 2).
    pub fn len(&self) -> usize {
        self.len
    }
    /// True when the particle did not cross the plane in the step.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl IntoIterator for StepCrossings {
    type Item = Crossing;
    type IntoIter = std::iter::Take<std::array::IntoIter<Crossing, 2>>;
    fn into_iter(self) -> Self::IntoIter {
        self.items.into_iter().take(self.len)
    }
}

/// Offsets s and directions of the crossings of f(s) = c + b s + ½ a s² through zero within one
/// step of length `dt`, in time order (at most two; the count is returned alongside). Inputs are
/// assumed finite; see the module doc for the convention.
#[inline(always)]
fn roots_in_step(c: f64, b: f64, a: f64, dt: f64) -> ([(f64, i8); 2], usize) {
    const NONE: ([(f64, i8); 2], usize) = ([(0.0, 0); 2], 0);
    let qa = 0.5 * a;
    let f_end = c + dt * (b + qa * dt);
    let above_start = c > 0.0;
    let above_end = f_end > 0.0;
    let disc = b * b - 4.0 * qa * c;
    // Cancellation-free forms of the roots with f' = −√D (down) and f' = +√D (up).
    let down = |sq: f64| {
        if b < 0.0 {
            2.0 * c / (sq - b)
        } else {
            -(b + sq) / (2.0 * qa)
        }
    };
    let up = |sq: f64| {
        if b > 0.0 {
            -2.0 * c / (b + sq)
        } else {
            (sq - b) / (2.0 * qa)
        }
    };
    if above_start != above_end {
        // Exactly one change of side in the step: the root is there (D ≥ 0 up to rounding, and
        // NaN only from overflow of b² or a·c); fix rounding at the ends.
        let sq = disc.max(0.0).sqrt();
        return if above_start {
            (
                [(down(sq).min(dt).max(f64::MIN_POSITIVE), DOWN), (0.0, 0)],
                1,
            )
        } else {
            ([(up(sq).clamp(0.0, dt), UP), (0.0, 0)], 1)
        };
    }
    if disc.is_nan() || disc <= 0.0 {
        // No real root, or a tangential touch: no change of side.
        return NONE;
    }
    // Same side at both ends: two crossings only if the parabola's vertex lies inside the step on
    // the other side (dip below and back, or rise above and back).
    let vertex = -b / a; // a == 0 gives ±∞ or NaN, which fails the range tests below.
    if !(vertex > 0.0 && vertex < dt) {
        return NONE;
    }
    let sq = disc.sqrt();
    if above_start && a > 0.0 {
        // f(0) > 0, f(dt) > 0, opening upwards: down at the first root, up at the second.
        let (s1, s2) = (down(sq), up(sq));
        if s1 > 0.0 && s2 < dt && s1 < s2 {
            return ([(s1, DOWN), (s2, UP)], 2);
        }
    } else if !above_start && a < 0.0 {
        // f(0) <= 0, f(dt) <= 0, opening downwards: up at the first root, down at the second.
        let (s1, s2) = (up(sq).max(0.0), down(sq).min(dt));
        if s1 < s2 {
            return ([(s1, UP), (s2, DOWN)], 2);
        }
    }
    NONE
}

#[inline(always)]
fn make_crossing(
    plane: &OutletPlane,
    step: &Step,
    id: u64,
    (s, direction): (f64, i8),
    p: &[f64; 3],
    v: &[f64; 3],
    a: &[f64; 3],
) -> Crossing {
    let x = p[0] + s * (v[0] + 0.5 * a[0] * s);
    let y = p[1] + s * (v[1] + 0.5 * a[1] * s);
    Crossing {
        time: step.start + s,
        id,
        x,
        y,
        r: (x - plane.cx).hypot(y - plane.cy),
        vx: v[0] + a[0] * s,
        vy: v[1] + a[1] * s,
        vz: v[2] + a[2] * s,
        direction,
    }
}

fn check_particle(index: usize, p: &[f64; 3], v: &[f64; 3], a: &[f64; 3]) -> Result<()> {
    for c in 0..3 {
        if !p[c].is_finite() {
            return Err(element_error3("positions", index, c, p[c], "m"));
        }
        if !v[c].is_finite() {
            return Err(element_error3("velocities", index, c, v[c], "m/s"));
        }
        if !a[c].is_finite() {
            return Err(element_error3("accelerations", index, c, a[c], "m/s²"));
        }
    }
    Ok(())
}

/// The crossings of `plane` by one particle during `step`, downward and upward, in time order.
///
/// `position` (m), `velocity` (m/s) and `acceleration` (m/s², = F/m) are the start-of-step values
/// of the velocity-Verlet step. Errors if any component is not finite.
pub fn crossings_in_step(
    plane: &OutletPlane,
    step: &Step,
    id: u64,
    position: &[f64; 3],
    velocity: &[f64; 3],
    acceleration: &[f64; 3],
) -> Result<StepCrossings> {
    check_particle(0, position, velocity, acceleration)?;
    let (roots, n) = roots_in_step(
        position[2] - plane.z0,
        velocity[2],
        acceleration[2],
        step.dt,
    );
    let mut out = StepCrossings {
        len: n,
        items: [StepCrossings::NONE; 2],
    };
    for (item, root) in out.items.iter_mut().zip(&roots[..n]) {
        *item = make_crossing(plane, step, id, *root, position, velocity, acceleration);
    }
    Ok(out)
}

/// Appends to `out` the crossings (downward and upward) of `plane` during `step` by all
/// particles, in slice order (each particle's in time order), and returns how many were appended.
///
/// `ids`, `positions` (m), `velocities` (m/s) and `accelerations` (m/s²) are start-of-step values
/// indexed alike. The loop allocates only when a crossing is pushed and `out` must grow.
/// Errors (before anything is appended for a length mismatch; at the first offending particle for
/// a non-finite component, with the crossings found before it kept in `out`) if the slices differ
/// in length or a component is not finite.
pub fn detect_crossings(
    plane: &OutletPlane,
    step: &Step,
    ids: &[u64],
    positions: &[[f64; 3]],
    velocities: &[[f64; 3]],
    accelerations: &[[f64; 3]],
    out: &mut Vec<Crossing>,
) -> Result<usize> {
    use crate::error::check_len;
    let n = ids.len();
    check_len("positions", positions.len(), n, "ids")?;
    check_len("velocities", velocities.len(), n, "ids")?;
    check_len("accelerations", accelerations.len(), n, "ids")?;
    let before = out.len();
    let z0 = plane.z0;
    let dt = step.dt;
    for i in 0..n {
        let (p, v, a) = (&positions[i], &velocities[i], &accelerations[i]);
        // One combined test keeps the common path branch-light; the slow path names the culprit.
        if !(p[0].is_finite()
            & p[1].is_finite()
            & p[2].is_finite()
            & v[0].is_finite()
            & v[1].is_finite()
            & v[2].is_finite()
            & a[0].is_finite()
            & a[1].is_finite()
            & a[2].is_finite())
        {
            check_particle(i, p, v, a)?;
        }
        let (roots, k) = roots_in_step(p[2] - z0, v[2], a[2], dt);
        for root in &roots[..k] {
            out.push(make_crossing(plane, step, ids[i], *root, p, v, a));
        }
    }
    Ok(out.len() - before)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::SplitMix64;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    /// The crossings of one particle in one step.
    fn cross(
        plane: &OutletPlane,
        step: &Step,
        p: [f64; 3],
        v: [f64; 3],
        a: [f64; 3],
    ) -> Vec<Crossing> {
        crossings_in_step(plane, step, 0, &p, &v, &a)
            .unwrap()
            .into_iter()
            .collect()
    }

    /// The single crossing of one particle in one step (panics unless there is exactly one).
    fn one(plane: &OutletPlane, step: &Step, p: [f64; 3], v: [f64; 3], a: [f64; 3]) -> Crossing {
        let c = cross(plane, step, p, v, a);
        assert_eq!(c.len(), 1, "{c:?}");
        c[0]
    }

    /// Velocity Verlet under a constant acceleration `a` (exact for a constant force), recording
    /// the crossings of every step; `kick(k, v)` may change the velocity after step k (a collision).
    fn integrate(
        plane: &OutletPlane,
        dt: f64,
        steps: usize,
        mut p: [f64; 3],
        mut v: [f64; 3],
        a: [f64; 3],
        mut kick: impl FnMut(usize, &[f64; 3], &mut [f64; 3]),
    ) -> Vec<Crossing> {
        let mut out = Vec::new();
        for k in 0..steps {
            let step = Step::new(k as f64 * dt, dt).unwrap();
            detect_crossings(plane, &step, &[7], &[p], &[v], &[a], &mut out).unwrap();
            for c in 0..3 {
                p[c] += dt * (v[c] + 0.5 * a[c] * dt);
                v[c] += a[c] * dt;
            }
            kick(k, &p, &mut v);
        }
        out
    }

    /// Ballistic particle integrated with velocity Verlet under constant gravity (exact for a
    /// constant force): exactly one crossing over the run, at the closed-form instant.
    #[test]
    fn ballistic_crossing_matches_closed_form() {
        let g: f64 = -10.0;
        let plane = OutletPlane::new(0.0, 0.1, -0.05).unwrap();
        let (x0, y0, z0) = (0.03, -0.02, 0.0137);
        let (vx0, vy0, vz0) = (0.21, -0.13, 0.4);
        let dt = 1e-4;
        // Closed form: z0 + vz0 T + g T²/2 = 0, the positive root.
        let tc = (-vz0 - (vz0 * vz0 - 2.0 * g * z0).sqrt()) / g;
        let out = integrate(
            &plane,
            dt,
            2000,
            [x0, y0, z0],
            [vx0, vy0, vz0],
            [0.0, 0.0, g],
            |_, _, _| {},
        );
        assert_eq!(out.len(), 1, "{out:?}");
        let c = out[0];
        assert_eq!((c.id, c.direction), (7, DOWN));
        assert!(rel(c.time, tc) < 1e-12, "time {} vs {}", c.time, tc);
        let (xe, ye) = (x0 + vx0 * tc, y0 + vy0 * tc);
        assert!(rel(c.x, xe) < 1e-12);
        assert!(rel(c.y, ye) < 1e-12);
        assert!(rel(c.vx, vx0) < 1e-12);
        assert!(rel(c.vy, vy0) < 1e-12);
        assert!(rel(c.vz, vz0 + g * tc) < 1e-12);
        assert!(rel(c.r, (xe - 0.1).hypot(ye + 0.05)) < 1e-12);
    }

    /// A sphere thrown up from below the plane: up through it, then down again, at the
    /// closed-form roots T = (−v ∓ √D)/g of z0 + v T + g T²/2 = 0 (D = v² − 2 g z0, g < 0), with
    /// vertical velocities v + g T = ±√D, equal and opposite (the parabola is symmetric about its
    /// vertex). Net count 0.
    #[test]
    fn ballistic_upward_crossing_matches_closed_form() {
        let g: f64 = -10.0;
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let (z0, vz0) = (-0.0123, 0.9);
        let disc = vz0 * vz0 - 2.0 * g * z0;
        let t_up = (-vz0 + disc.sqrt()) / g;
        let t_down = (-vz0 - disc.sqrt()) / g;
        let out = integrate(
            &plane,
            1e-4,
            3000,
            [0.01, 0.0, z0],
            [0.0, 0.0, vz0],
            [0.0, 0.0, g],
            |_, _, _| {},
        );
        assert_eq!(out.len(), 2, "{out:?}");
        assert_eq!((out[0].direction, out[1].direction), (UP, DOWN));
        assert!(rel(out[0].time, t_up) < 1e-12, "{} vs {t_up}", out[0].time);
        assert!(
            rel(out[1].time, t_down) < 1e-12,
            "{} vs {t_down}",
            out[1].time
        );
        assert!(rel(out[0].vz, disc.sqrt()) < 1e-12);
        assert!(rel(out[1].vz, -disc.sqrt()) < 1e-12);
        assert_eq!(out.iter().map(|c| c.direction as i64).sum::<i64>(), 0);
    }

    /// The re-crossing the net count is for: a sphere falls through the plane, is kicked back up
    /// below it (a collision reversing its vertical velocity), rises above the plane and falls
    /// through again. Three crossings, down, up, down, in time order, counting once net. The
    /// second passage is ballistic above the plane, so its up and down speeds are equal (to
    /// rounding: relative 1e-12 covers the ~1e-16 per-step error of exact constant-force Verlet
    /// over a few hundred steps).
    #[test]
    fn recrossing_sphere_counts_once_net() {
        let g: f64 = -10.0;
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let mut kicked = false;
        let out = integrate(
            &plane,
            1e-4,
            4000,
            [0.0, 0.0, 0.01],
            [0.0, 0.0, -0.5],
            [0.0, 0.0, g],
            |_, p, v| {
                if !kicked && p[2] < -0.004 {
                    v[2] = -v[2] * 0.9;
                    kicked = true;
                }
            },
        );
        let dirs: Vec<i8> = out.iter().map(|c| c.direction).collect();
        assert_eq!(dirs, vec![DOWN, UP, DOWN], "{out:?}");
        assert!(out.windows(2).all(|w| w[0].time < w[1].time));
        assert_eq!(dirs.iter().map(|&d| d as i64).sum::<i64>(), 1);
        assert!(out[1].vz > 0.0 && out[0].vz < 0.0 && out[2].vz < 0.0);
        assert!(rel(out[2].vz, -out[1].vz) < 1e-12, "{out:?}");
    }

    /// Single step with a_z = 0 and with a_z != 0 against the textbook root.
    #[test]
    fn single_step_roots() {
        let plane = OutletPlane::new(1.0, 0.0, 0.0).unwrap();
        let step = Step::new(2.0, 0.5).unwrap();
        // Linear: z = 1.1 - 0.4 s reaches 1 at s = 0.25.
        let c = one(&plane, &step, [0.0, 0.0, 1.1], [1.0, 0.0, -0.4], [0.0; 3]);
        assert!(rel(c.time, 2.25) < 1e-14);
        assert!(rel(c.x, 0.25) < 1e-14);
        assert_eq!(c.direction, DOWN);
        // Linear upwards: z = 0.9 + 0.4 s reaches 1 at s = 0.25.
        let c = one(&plane, &step, [0.0, 0.0, 0.9], [1.0, 0.0, 0.4], [0.0; 3]);
        assert!(rel(c.time, 2.25) < 1e-14);
        assert_eq!((c.direction, c.vz), (UP, 0.4));
        // Quadratic with v_z > 0 (goes up first, then falls through within the step).
        let (dz, vz, az): (f64, f64, f64) = (0.001, 0.5, -10.0);
        let s = (-vz - (vz * vz + 2.0 * az.abs() * dz).sqrt()) / az;
        assert!(s < 0.5);
        let c = one(
            &plane,
            &step,
            [0.0, 0.0, 1.0 + dz],
            [0.0, 0.0, vz],
            [0.0, 0.0, az],
        );
        assert!(rel(c.time - 2.0, s) < 1e-12);
        assert!(rel(c.vz, vz + az * s) < 1e-12);
        // The mirror image: from below, moving down first, then pushed up through the plane.
        let (dz, vz, az): (f64, f64, f64) = (-0.001, -0.5, 10.0);
        let s = (-vz + (vz * vz - 2.0 * az * dz).sqrt()) / az;
        let c = one(
            &plane,
            &step,
            [0.0, 0.0, 1.0 + dz],
            [0.0, 0.0, vz],
            [0.0, 0.0, az],
        );
        assert_eq!(c.direction, UP);
        assert!(rel(c.time - 2.0, s) < 1e-12);
        assert!(rel(c.vz, vz + az * s) < 1e-12);
        // Tiny dz with large downward velocity: the naive formula would cancel.
        let plane0 = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let (dz, vz, az) = (1e-12, -3.0, -10.0);
        let step0 = Step::new(0.0, 0.5).unwrap();
        let c = one(
            &plane0,
            &step0,
            [0.0, 0.0, dz],
            [1.0, 0.0, vz],
            [0.0, 0.0, az],
        );
        // s = dz/|vz| + (a/2) s²/|vz|·(−1)…: the correction is a dz/(2 vz²) ≈ 6e-13 relative, so
        // s = dz/3 to 1e-11; the naive (−B − √D)/2A would lose ~5 digits to cancellation here.
        assert!(rel(c.time, dz / 3.0) < 1e-11, "{}", c.time);
        assert!(rel(c.x, dz / 3.0) < 1e-11);
        // The same upwards: tiny depth, large upward velocity, decelerating.
        let c = one(
            &plane0,
            &step0,
            [0.0, 0.0, -dz],
            [1.0, 0.0, 3.0],
            [0.0, 0.0, az],
        );
        assert_eq!(c.direction, UP);
        assert!(rel(c.time, dz / 3.0) < 1e-11, "{}", c.time);
    }

    #[test]
    fn staying_on_one_side_not_recorded() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let step = Step::new(0.0, 1e-3).unwrap();
        let cases: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
            // above, moving down but not reaching
            ([0.0, 0.0, 1e-2], [0.0, 0.0, -1.0], [0.0, 0.0, -10.0]),
            // above, moving up
            ([0.0, 0.0, 1e-2], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
            // below, moving down
            ([0.0, 0.0, -1e-2], [0.0, 0.0, -1.0], [0.0, 0.0, -10.0]),
            // below, moving up but not reaching
            ([0.0, 0.0, -1e-2], [0.0, 0.0, 1.0], [0.0, 0.0, -10.0]),
            // at rest exactly on the plane, accelerating down (never above)
            ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -10.0]),
            // below, touching the plane tangentially at the vertex (f = f' = 0 at s = 1e-4)
            ([0.0, 0.0, -5e-8], [0.0, 0.0, 1e-3], [0.0, 0.0, -10.0]),
        ];
        for (p, v, a) in cases {
            assert!(cross(&plane, &step, p, v, a).is_empty(), "{p:?} {v:?}");
        }
    }

    /// The end point s = dt belongs to the step; the next step, starting on the plane, adds nothing.
    #[test]
    fn crossing_at_step_end_counted_once() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        // f(s) = 1 - 0.5 s - 0.5 s²: root exactly at s = 1 (D = 2.25, √D = 1.5 exactly).
        let (p, v, a) = ([0.0, 0.0, 1.0], [0.0, 0.0, -0.5], [0.0, 0.0, -1.0]);
        let step = Step::new(0.0, 1.0).unwrap();
        let c = one(&plane, &step, p, v, a);
        assert_eq!(c.time, 1.0);
        assert_eq!(c.vz, -1.5);
        // End of step: z = 1 - 0.5 - 0.5 = 0 exactly, v = -1.5.
        let step2 = Step::new(1.0, 1.0).unwrap();
        assert!(cross(&plane, &step2, [0.0; 3], [0.0, 0.0, -1.5], a).is_empty());
        // Same with a_z = 0: z = 0.5 - 0.25 s, root at s = 2 = dt.
        let step = Step::new(0.0, 2.0).unwrap();
        let c = one(&plane, &step, [0.0, 0.0, 0.5], [0.0, 0.0, -0.25], [0.0; 3]);
        assert_eq!(c.time, 2.0);
        let next = Step::new(2.0, 2.0).unwrap();
        assert!(cross(&plane, &next, [0.0; 3], [0.0, 0.0, -0.25], [0.0; 3]).is_empty());
    }

    /// Reaching the plane exactly at the end of a step from below is not yet an upward crossing
    /// (on the plane is not above); the next step, rising from the plane, records it at s = 0.
    #[test]
    fn upward_crossing_at_step_boundary_counted_once() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        // f(s) = -1 + 0.5 s + 0.5 s²: reaches 0 exactly at s = 1 moving up at 1.5.
        let a = [0.0, 0.0, 1.0];
        let step = Step::new(0.0, 1.0).unwrap();
        assert!(cross(&plane, &step, [0.0, 0.0, -1.0], [0.0, 0.0, 0.5], a).is_empty());
        let next = Step::new(1.0, 1.0).unwrap();
        let c = one(&plane, &next, [0.0; 3], [0.0, 0.0, 1.5], a);
        assert_eq!((c.time, c.direction, c.vz), (1.0, UP, 1.5));
    }

    /// Starting exactly on the plane: not counted down at s = 0; rising above and coming back
    /// within the step is an upward crossing at s = 0 and a downward one when it returns.
    #[test]
    fn start_on_plane_not_double_counted() {
        let plane = OutletPlane::new(0.5, 0.0, 0.0).unwrap();
        let step = Step::new(0.0, 0.1).unwrap();
        assert!(cross(
            &plane,
            &step,
            [0.0, 0.0, 0.5],
            [0.0, 0.0, -1.0],
            [0.0, 0.0, -10.0]
        )
        .is_empty());
        // Up at 0.2 m/s under -10 m/s²: back on the plane at s = 0.04 < dt.
        let c = cross(
            &plane,
            &step,
            [0.0, 0.0, 0.5],
            [0.0, 0.0, 0.2],
            [0.0, 0.0, -10.0],
        );
        assert_eq!(c.len(), 2, "{c:?}");
        assert_eq!((c[0].time, c[0].direction, c[0].vz), (0.0, UP, 0.2));
        assert_eq!(c[1].direction, DOWN);
        assert!(rel(c[1].time, 0.04) < 1e-12);
        assert!(rel(c[1].vz, -0.2) < 1e-12);
    }

    /// Dips below and comes back above within one step: down at the first root, up at the second.
    #[test]
    fn dip_within_step_is_down_then_up() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let step = Step::new(0.0, 1.0).unwrap();
        // f = 0.01 - 0.5 s + 2 s² : roots (0.5 ± sqrt(0.25 - 0.08))/4.
        let c = cross(
            &plane,
            &step,
            [0.0, 0.0, 0.01],
            [0.0, 0.0, -0.5],
            [0.0, 0.0, 4.0],
        );
        assert_eq!(c.len(), 2, "{c:?}");
        let s1 = (0.5 - 0.17f64.sqrt()) / 4.0;
        let s2 = (0.5 + 0.17f64.sqrt()) / 4.0;
        assert!(rel(c[0].time, s1) < 1e-12 && c[0].direction == DOWN && c[0].vz < 0.0);
        assert!(rel(c[1].time, s2) < 1e-12 && c[1].direction == UP && c[1].vz > 0.0);
        // The mirror image: rises above and falls back, up then down.
        let c = cross(
            &plane,
            &step,
            [0.0, 0.0, -0.01],
            [0.0, 0.0, 0.5],
            [0.0, 0.0, -4.0],
        );
        assert_eq!(c.len(), 2, "{c:?}");
        assert!(rel(c[0].time, s1) < 1e-12 && c[0].direction == UP);
        assert!(rel(c[1].time, s2) < 1e-12 && c[1].direction == DOWN);
    }

    /// Over any sequence of steps the net count of a particle is (above at the start) − (above at
    /// the end), however it moves. Random parabolas (velocity and acceleration drawn afresh every
    /// step, heights within a few step-lengths of the plane, now and then exactly on it), each
    /// step's end height computed as the detection evaluates f(dt): every step's net count must be
    /// its change of side exactly, its crossings inside the step in time order with
    /// sign(vz) = −direction. This is the identity that makes the net count exact: no change of
    /// side is lost or counted twice at a step boundary.
    #[test]
    fn net_count_is_the_change_of_side() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let mut rng = SplitMix64::new(0x00c0_55ed);
        let dt = 1e-3;
        let mut seen = [0usize; 3];
        for _ in 0..200 {
            let mut z = (rng.next_f64() - 0.5) * 4e-3;
            let (start, mut net) = (z > 0.0, 0i64);
            for k in 0..500 {
                let v = [0.0, 0.0, (rng.next_f64() - 0.5) * 4.0];
                let a = [0.0, 0.0, (rng.next_f64() - 0.5) * 2e4];
                let step = Step::new(k as f64 * dt, dt).unwrap();
                let c = crossings_in_step(&plane, &step, 0, &[0.0, 0.0, z], &v, &a).unwrap();
                for x in c.as_slice() {
                    assert!(
                        x.time >= step.start() && x.time <= step.start() + dt,
                        "{x:?}"
                    );
                    assert_eq!(x.vz.signum() as i8, -x.direction, "{x:?}");
                }
                assert!(c.as_slice().windows(2).all(|w| w[0].time <= w[1].time));
                let d: i64 = c.as_slice().iter().map(|x| x.direction as i64).sum();
                let end = z + dt * (v[2] + 0.5 * a[2] * dt);
                assert_eq!(
                    d,
                    (z > 0.0) as i64 - (end > 0.0) as i64,
                    "z {z}, {v:?}, {a:?}"
                );
                net += d;
                seen[c.len()] += 1;
                z = if rng.next_f64() < 0.05 { 0.0 } else { end };
                if z == 0.0 {
                    net += (end > 0.0) as i64; // the jump to the plane is a change of side too
                }
            }
            assert_eq!(net, start as i64 - (z > 0.0) as i64);
        }
        // The draws reach every case: no crossing, one, and two in a step.
        assert!(seen.iter().all(|&n| n > 1000), "{seen:?}");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(Step::new(0.0, 0.0)
            .unwrap_err()
            .to_string()
            .contains("dt = 0"));
        assert!(Step::new(f64::NAN, 1.0).is_err());
        assert!(OutletPlane::new(f64::INFINITY, 0.0, 0.0).is_err());
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let step = Step::new(0.0, 1.0).unwrap();
        let mut out = Vec::new();
        let e = detect_crossings(
            &plane,
            &step,
            &[0, 1],
            &[[0.0; 3]; 2],
            &[[0.0; 3], [0.0, f64::NAN, 0.0]],
            &[[0.0; 3]; 2],
            &mut out,
        )
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "velocities[1][1] = NaN is out of range (allowed: finite, in m/s)"
        );
        let e = detect_crossings(
            &plane,
            &step,
            &[0],
            &[[0.0; 3]; 2],
            &[[0.0; 3]],
            &[[0.0; 3]],
            &mut out,
        )
        .unwrap_err();
        assert!(e.to_string().contains("positions has length 2"));
    }

    /// Batch over many particles: no allocation when nothing crosses, and the batch agrees with
    /// the single-particle function.
    #[test]
    fn batch_agrees_with_single() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let step = Step::new(1.0, 1e-3).unwrap();
        let n = 1000;
        let ids: Vec<u64> = (0..n as u64).collect();
        let pos: Vec<[f64; 3]> = (0..n)
            .map(|i| [i as f64 * 1e-3, 0.0, (i as f64 - 500.0) * 1e-5])
            .collect();
        // Even particles fall, odd ones rise.
        let vel: Vec<[f64; 3]> = (0..n)
            .map(|i| [0.0, 0.0, if i % 2 == 0 { -1.0 } else { 1.0 }])
            .collect();
        let acc = vec![[0.0, 0.0, -10.0]; n];
        let mut out = Vec::with_capacity(0);
        let high: Vec<[f64; 3]> = pos.iter().map(|p| [p[0], p[1], p[2] + 1.0]).collect();
        assert_eq!(
            detect_crossings(&plane, &step, &ids, &high, &vel, &acc, &mut out).unwrap(),
            0
        );
        assert_eq!(out.capacity(), 0);
        let k = detect_crossings(&plane, &step, &ids, &pos, &vel, &acc, &mut out).unwrap();
        let single: Vec<Crossing> = (0..n)
            .flat_map(|i| {
                crossings_in_step(&plane, &step, ids[i], &pos[i], &vel[i], &acc[i]).unwrap()
            })
            .collect();
        assert_eq!(out, single);
        // Falling: z in (0, |vz| dt + |a| dt²/2 = 1.005e-3] cross down (50 even i in 501..=600).
        // Rising: z in (−(vz dt − |a| dt²/2), 0] = (−0.995e-3, 0] cross up (50 odd i in 401..=499).
        let down = out.iter().filter(|c| c.direction == DOWN).count();
        let up = out.iter().filter(|c| c.direction == UP).count();
        assert_eq!((down, up, k), (50, 50, 100));
    }
}
