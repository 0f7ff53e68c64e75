//! Downward crossings of the horizontal sampling plane z = z0 (SPEC §2 step 4, "velocity").
//!
//! Within one velocity-Verlet step the engine moves a particle along the exact parabola
//!
//! ```text
//!     x(s) = x + v s + ½ a s²,   0 ≤ s ≤ dt,
//! ```
//!
//! with position `x`, velocity `v` and acceleration `a = F/m` all taken at the start of the step
//! (time `t`). The crossing instant is the root s* of the quadratic
//! f(s) = z(s) − z0 = ½ a_z s² + v_z s + (z − z0) at which f' = v_z + a_z s* < 0, and the
//! recorded position and velocity are x(s*), v(s*) = v + a s* of the same parabola — so the record
//! is exact for a ballistic particle and as accurate as the integrator otherwise. Reference: Maza
//! et al. 2013, "the mean vertical velocity … accounting for all the particles that cross a plane
//! defined by the bottom wall".
//!
//! # Convention (no double counting)
//! A particle is *above* the plane when z > z0 and *at or below* it when z ≤ z0. A downward
//! crossing is a passage from above to at-or-below; it is attributed to the step whose half-open
//! time interval (t, t + dt] contains the crossing instant. Consequently
//! - a particle reaching z = z0 exactly at the end of a step is counted in that step, and not
//!   again in the next step (which starts with z = z0, i.e. not above);
//! - a particle that starts a step exactly on the plane is not counted at s = 0, but is counted
//!   if it rises above the plane and comes back within the step;
//! - a tangential touch (f = f' = 0) is not a crossing.
//!
//! A quadratic has at most one root with f' < 0, so there is at most one downward crossing per
//! particle per step, and it is the first one in range. Whether the crossing lies in the step is
//! decided from the signs of f(0) and f(dt) (f(dt) evaluated as `dz + dt·(v_z + ½ a_z dt)`),
//! not from the rounded root, so a crossing near the end of a step is never lost or counted
//! twice because of rounding in the root; the root is then computed with the cancellation-free
//! form (`2C / (√D − B)` for B < 0, `−(B + √D) / 2A` otherwise, with A = ½a_z, B = v_z,
//! C = z − z0, D = B² − 4AC), which also covers a_z = 0, and rounded values just outside
//! (0, dt] are brought back to the step boundary.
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

/// A recorded downward crossing of the sampling plane.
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
    /// Vertical velocity at the crossing instant (m/s); negative (downwards) for every crossing.
    pub vz: f64,
}

/// Offset s ∈ (0, dt] of the downward crossing of f(s) = c + b s + ½ a s² through zero, if any.
/// Inputs are assumed finite; see the module doc for the convention.
#[inline(always)]
fn downward_root(c: f64, b: f64, a: f64, dt: f64) -> Option<f64> {
    let qa = 0.5 * a;
    let f_end = c + dt * (b + qa * dt);
    let above_start = c > 0.0;
    let above_end = f_end > 0.0;
    if !above_start && above_end {
        // Net upward passage: the only downward root (if any) lies outside the step.
        return None;
    }
    let disc = b * b - 4.0 * qa * c;
    if disc.is_nan() || disc <= 0.0 {
        // No real root, or a tangential touch (NaN only from overflow of b² or a·c).
        return None;
    }
    let sq = disc.sqrt();
    // Cancellation-free form of the root with f' = -sqrt(D).
    let s = if b < 0.0 {
        2.0 * c / (sq - b)
    } else {
        -(b + sq) / (2.0 * qa)
    };
    if above_start && !above_end {
        // Exactly one sign change in (0, dt]: the root is there; fix rounding at the ends.
        return Some(s.min(dt).max(f64::MIN_POSITIVE));
    }
    // Same side at both ends: a crossing happens only if the parabola's vertex lies inside the
    // step on the other side (dip below and back, or rise above and back).
    let vertex = -b / a; // a == 0 gives ±∞ or NaN, which fails the range tests below.
    if above_start {
        // f(0) > 0, f(dt) > 0: dip requires a > 0 and the vertex in (0, dt).
        (a > 0.0 && vertex > 0.0 && vertex < dt && s > 0.0 && s < dt).then_some(s)
    } else {
        // f(0) <= 0, f(dt) <= 0: rise above and back requires a < 0 and the vertex in (0, dt).
        (a < 0.0 && vertex > 0.0 && vertex < dt).then(|| s.min(dt).max(f64::MIN_POSITIVE))
    }
}

#[inline(always)]
fn make_crossing(
    plane: &OutletPlane,
    step: &Step,
    id: u64,
    s: f64,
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

/// Downward crossing of `plane` by one particle during `step`, if any.
///
/// `position` (m), `velocity` (m/s) and `acceleration` (m/s², = F/m) are the start-of-step values
/// of the velocity-Verlet step. Errors if any component is not finite.
pub fn crossing_in_step(
    plane: &OutletPlane,
    step: &Step,
    id: u64,
    position: &[f64; 3],
    velocity: &[f64; 3],
    acceleration: &[f64; 3],
) -> Result<Option<Crossing>> {
    check_particle(0, position, velocity, acceleration)?;
    Ok(downward_root(
        position[2] - plane.z0,
        velocity[2],
        acceleration[2],
        step.dt,
    )
    .map(|s| make_crossing(plane, step, id, s, position, velocity, acceleration)))
}

/// Appends to `out` the downward crossings of `plane` during `step` by all particles, in slice
/// order, and returns how many were appended.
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
        if let Some(s) = downward_root(p[2] - z0, v[2], a[2], dt) {
            out.push(make_crossing(plane, step, ids[i], s, p, v, a));
        }
    }
    Ok(out.len() - before)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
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
        let mut p = [x0, y0, z0];
        let mut v = [vx0, vy0, vz0];
        let a = [0.0, 0.0, g];
        let mut out = Vec::new();
        let mut t = 0.0;
        for k in 0..2000 {
            let step = Step::new(t, dt).unwrap();
            detect_crossings(&plane, &step, &[7], &[p], &[v], &[a], &mut out).unwrap();
            for c in 0..3 {
                p[c] += dt * (v[c] + 0.5 * a[c] * dt);
                v[c] += a[c] * dt;
            }
            t = (k + 1) as f64 * dt;
        }
        assert_eq!(out.len(), 1, "{out:?}");
        let c = out[0];
        assert_eq!(c.id, 7);
        assert!(rel(c.time, tc) < 1e-12, "time {} vs {}", c.time, tc);
        let (xe, ye) = (x0 + vx0 * tc, y0 + vy0 * tc);
        assert!(rel(c.x, xe) < 1e-12);
        assert!(rel(c.y, ye) < 1e-12);
        assert!(rel(c.vx, vx0) < 1e-12);
        assert!(rel(c.vy, vy0) < 1e-12);
        assert!(rel(c.vz, vz0 + g * tc) < 1e-12);
        assert!(rel(c.r, (xe - 0.1).hypot(ye + 0.05)) < 1e-12);
    }

    /// Single step with a_z = 0 and with a_z != 0 against the textbook root.
    #[test]
    fn single_step_roots() {
        let plane = OutletPlane::new(1.0, 0.0, 0.0).unwrap();
        let step = Step::new(2.0, 0.5).unwrap();
        // Linear: z = 1.1 - 0.4 s reaches 1 at s = 0.25.
        let c = crossing_in_step(
            &plane,
            &step,
            1,
            &[0.0, 0.0, 1.1],
            &[1.0, 0.0, -0.4],
            &[0.0; 3],
        )
        .unwrap()
        .unwrap();
        assert!(rel(c.time, 2.25) < 1e-14);
        assert!(rel(c.x, 0.25) < 1e-14);
        // Quadratic with v_z > 0 (goes up first, then falls through within the step).
        let (dz, vz, az): (f64, f64, f64) = (0.001, 0.5, -10.0);
        let s = (-vz - (vz * vz + 2.0 * az.abs() * dz).sqrt()) / az;
        assert!(s < 0.5);
        let c = crossing_in_step(
            &plane,
            &step,
            1,
            &[0.0, 0.0, 1.0 + dz],
            &[0.0, 0.0, vz],
            &[0.0, 0.0, az],
        )
        .unwrap()
        .unwrap();
        assert!(rel(c.time - 2.0, s) < 1e-12);
        assert!(rel(c.vz, vz + az * s) < 1e-12);
        // Tiny dz with large downward velocity: the naive formula would cancel.
        let plane0 = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let (dz, vz, az) = (1e-12, -3.0, -10.0);
        let step0 = Step::new(0.0, 0.5).unwrap();
        let c = crossing_in_step(
            &plane0,
            &step0,
            1,
            &[0.0, 0.0, dz],
            &[1.0, 0.0, vz],
            &[0.0, 0.0, az],
        )
        .unwrap()
        .unwrap();
        // s = dz/|vz| + (a/2) s²/|vz|·(−1)…: the correction is a dz/(2 vz²) ≈ 6e-13 relative, so
        // s = dz/3 to 1e-11; the naive (−B − √D)/2A would lose ~5 digits to cancellation here.
        assert!(rel(c.time, dz / 3.0) < 1e-11, "{}", c.time);
        assert!(rel(c.x, dz / 3.0) < 1e-11);
    }

    #[test]
    fn upward_or_staying_above_not_recorded() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let step = Step::new(0.0, 1e-3).unwrap();
        let cases: [([f64; 3], [f64; 3], [f64; 3]); 5] = [
            // moving up from below through the plane
            ([0.0, 0.0, -1e-4], [0.0, 0.0, 1.0], [0.0, 0.0, -10.0]),
            // above, moving down but not reaching
            ([0.0, 0.0, 1e-2], [0.0, 0.0, -1.0], [0.0, 0.0, -10.0]),
            // above, moving up
            ([0.0, 0.0, 1e-2], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]),
            // below, moving down
            ([0.0, 0.0, -1e-2], [0.0, 0.0, -1.0], [0.0, 0.0, -10.0]),
            // at rest exactly on the plane, accelerating down (never above)
            ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -10.0]),
        ];
        for (p, v, a) in cases {
            assert_eq!(
                crossing_in_step(&plane, &step, 0, &p, &v, &a).unwrap(),
                None,
                "{p:?} {v:?}"
            );
        }
    }

    /// The end point s = dt belongs to the step; the next step, starting on the plane, adds nothing.
    #[test]
    fn crossing_at_step_end_counted_once() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        // f(s) = 1 - 0.5 s - 0.5 s²: root exactly at s = 1 (D = 2.25, √D = 1.5 exactly).
        let (p, v, a) = ([0.0, 0.0, 1.0], [0.0, 0.0, -0.5], [0.0, 0.0, -1.0]);
        let step = Step::new(0.0, 1.0).unwrap();
        let c = crossing_in_step(&plane, &step, 3, &p, &v, &a)
            .unwrap()
            .unwrap();
        assert_eq!(c.time, 1.0);
        assert_eq!(c.vz, -1.5);
        // End of step: z = 1 - 0.5 - 0.5 = 0 exactly, v = -1.5.
        let step2 = Step::new(1.0, 1.0).unwrap();
        let next =
            crossing_in_step(&plane, &step2, 3, &[0.0, 0.0, 0.0], &[0.0, 0.0, -1.5], &a).unwrap();
        assert_eq!(next, None);
        // Same with a_z = 0: z = 0.5 - 0.25 s, root at s = 2 = dt.
        let step = Step::new(0.0, 2.0).unwrap();
        let c = crossing_in_step(
            &plane,
            &step,
            3,
            &[0.0, 0.0, 0.5],
            &[0.0, 0.0, -0.25],
            &[0.0; 3],
        )
        .unwrap()
        .unwrap();
        assert_eq!(c.time, 2.0);
        let next = crossing_in_step(
            &plane,
            &Step::new(2.0, 2.0).unwrap(),
            3,
            &[0.0; 3],
            &[0.0, 0.0, -0.25],
            &[0.0; 3],
        )
        .unwrap();
        assert_eq!(next, None);
    }

    /// Starting exactly on the plane: not counted at s = 0, but counted if it goes above and
    /// returns within the step.
    #[test]
    fn start_on_plane_not_double_counted() {
        let plane = OutletPlane::new(0.5, 0.0, 0.0).unwrap();
        let step = Step::new(0.0, 0.1).unwrap();
        let down = crossing_in_step(
            &plane,
            &step,
            0,
            &[0.0, 0.0, 0.5],
            &[0.0, 0.0, -1.0],
            &[0.0, 0.0, -10.0],
        )
        .unwrap();
        assert_eq!(down, None);
        // Up at 0.2 m/s under -10 m/s²: back on the plane at s = 0.04 < dt.
        let c = crossing_in_step(
            &plane,
            &step,
            0,
            &[0.0, 0.0, 0.5],
            &[0.0, 0.0, 0.2],
            &[0.0, 0.0, -10.0],
        )
        .unwrap()
        .unwrap();
        assert!(rel(c.time, 0.04) < 1e-12);
        assert!(rel(c.vz, -0.2) < 1e-12);
    }

    /// Dips below and comes back above within one step: one crossing (downward), at the first root.
    #[test]
    fn dip_within_step_is_one_crossing() {
        let plane = OutletPlane::new(0.0, 0.0, 0.0).unwrap();
        let step = Step::new(0.0, 1.0).unwrap();
        // f = 0.01 - 0.5 s + 2 s² : roots (0.5 ± sqrt(0.25 - 0.08))/4.
        let c = crossing_in_step(
            &plane,
            &step,
            0,
            &[0.0, 0.0, 0.01],
            &[0.0, 0.0, -0.5],
            &[0.0, 0.0, 4.0],
        )
        .unwrap()
        .unwrap();
        let s1 = (0.5 - 0.17f64.sqrt()) / 4.0;
        assert!(rel(c.time, s1) < 1e-12);
        assert!(c.vz < 0.0);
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
        let vel = vec![[0.0, 0.0, -1.0]; n];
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
            .filter_map(|i| {
                crossing_in_step(&plane, &step, ids[i], &pos[i], &vel[i], &acc[i]).unwrap()
            })
            .collect();
        assert_eq!(out, single);
        // z in (0, 1e-3 + 5e-6]: those with 0 < z <= |vz| dt + |a| dt²/2 = 1.005e-3 cross.
        assert_eq!(k, 100);
    }
}
