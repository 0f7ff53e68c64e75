//! The fill: a random granular gas poured onto the closed plate, settled with a softened
//! contact and a larger time step, then stiffened in stages to the scene's k_n and Δt.
//!
//! * **Gas** ([`granular_gas`]): N spheres at solid fraction `fill.gas_fraction`, either at
//!   random non-overlapping positions (rejection sampling on a cell hash) or on a jittered
//!   simple-cubic lattice, which reaches a denser gas (a shorter fall onto the plate). Each
//!   sphere starts with speed `fill.gas_speed` in a random direction.
//! * **Stages** ([`Silo::fill_stages`]): stage i of s has k_n / f_i and Δt √f_i with
//!   f_i = soften^(1 − i/s), so each stage resolves a contact with the scene's steps per contact.
//!   The first stage ends when the kinetic energy per particle (of the spheres deeper than
//!   `fill.settle_below_top` under the highest one) falls below `fill.ke_threshold`;
//!   each later one lasts at least `fill.stage_time` and then ends the same way, so the overlaps
//!   relax to the new stiffness before the next. Switching from k to k' rescales every stored
//!   tangential elongation ξ by k_t/k_t' = k/k' (the stored tangential forces carry over), and the
//!   jump of the elastic energy, E_n (k'/k − 1) + E_t (k/k' − 1), is booked as input for the
//!   guard. The last stage has the scene's stiffness: its settling test is the fill's.
//! * **Report** ([`report`]): the settled column's top, bulk φ away from the walls, the mean
//!   coordination number, the largest overlap, and the pressure on the bottom plate against
//!   Janssen's (1895) p(H) = p_sat (1 − exp(−H/λ)), p_sat = ρ_b g R_c / (2 μ K), λ = R_c / (2 μ K),
//!   ρ_b = φ_bulk ρ (Nedderman 1992, ch. 3).

use super::RunError;
use crate::rng::Rng;
use crate::scene::{Placement, Silo};
use crate::summary::finite;
use dem_core::{ParticleInit, Simulation, Vec3};
use serde::{Deserialize, Serialize};

/// The granular gas: positions by `fill.placement`, then the random initial velocities.
pub fn granular_gas(scene: &Silo, rng: &mut Rng) -> Result<Vec<ParticleInit>, RunError> {
    let mut gas = match scene.fill.placement {
        Placement::Random => random_gas(scene, rng)?,
        Placement::Lattice => lattice_gas(scene, rng),
    };
    let speed = scene.fill.gas_speed;
    if speed > 0.0 {
        for p in &mut gas {
            // Uniform on the sphere (Archimedes): z uniform in [−1, 1], azimuth uniform.
            let z = 2.0 * rng.uniform() - 1.0;
            let phi = 2.0 * std::f64::consts::PI * rng.uniform();
            let s = (1.0 - z * z).max(0.0).sqrt();
            p.velocity = Vec3::new(s * phi.cos(), s * phi.sin(), z) * speed;
        }
    }
    Ok(gas)
}

/// A simple-cubic lattice filled from the plate upwards, spacing a = d (π / 6φ)^(1/3) so that
/// the gas has solid fraction φ, each node displaced by a uniform random offset of at most
/// (a − d)/2 per axis: two spheres are then at least a − (a − d) = d apart. The nodes of the
/// last, partly filled layer are chosen at random. Only nodes whose whole jitter box lies inside
/// the cylinder are used (the scene's validation keeps the container wider than a sphere).
fn lattice_gas(scene: &Silo, rng: &mut Rng) -> Vec<ParticleInit> {
    let n = scene.particles.count;
    let r = scene.particles.radius;
    let d = 2.0 * r;
    let rc = scene.container.radius - r * 1.0001;
    let phi = scene.fill.gas_fraction;
    let a = d * (std::f64::consts::PI / (6.0 * phi)).cbrt();
    // (Capped so that the node on the axis always fits: a narrow container keeps one column.)
    let h = (0.4999 * (a - d)).min(0.999 * rc.max(0.0) / std::f64::consts::SQRT_2);
    // The nodes of one layer: (x, y) on the square grid, centred on the axis.
    let m = (rc / a).floor() as i64;
    let layer: Vec<(f64, f64)> = (-m..=m)
        .flat_map(|i| (-m..=m).map(move |j| (i as f64 * a, j as f64 * a)))
        .filter(|&(x, y)| (x * x + y * y).sqrt() + h * std::f64::consts::SQRT_2 <= rc)
        .collect();
    let layer = if layer.is_empty() {
        vec![(0.0, 0.0)]
    } else {
        layer
    };
    let per_layer = layer.len();
    let mut out = Vec::with_capacity(n);
    let z0 = r * 1.0001 + h;
    let mut k = 0usize;
    while out.len() < n {
        let z = z0 + k as f64 * a;
        let mut nodes = layer.clone();
        let take = (n - out.len()).min(per_layer);
        if take < nodes.len() {
            // A partial Fisher–Yates shuffle picks `take` nodes of the top layer at random.
            let len = nodes.len();
            for i in 0..take {
                let j = i + (rng.uniform() * (len - i) as f64) as usize;
                nodes.swap(i, j.min(len - 1));
            }
            nodes.truncate(take);
        }
        for (x, y) in nodes {
            let mut jitter = || h * (2.0 * rng.uniform() - 1.0);
            let p = Vec3::new(x + jitter(), y + jitter(), z + jitter());
            out.push(ParticleInit::at_rest(p, r));
        }
        k += 1;
    }
    out
}

/// Random non-overlapping positions for the granular gas (cell-hashed rejection sampling).
fn random_gas(scene: &Silo, rng: &mut Rng) -> Result<Vec<ParticleInit>, RunError> {
    let n = scene.particles.count;
    let r = scene.particles.radius;
    let rc = scene.container.radius - r * 1.0001;
    let vp = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let height = n as f64 * vp / (scene.fill.gas_fraction * std::f64::consts::PI * rc * rc);
    let (z0, z1) = (r * 1.0001, r * 1.0001 + height);
    let cell = 2.0 * r;
    let nc = ((2.0 * rc / cell).ceil() as usize).max(1);
    let nz = ((height / cell).ceil() as usize).max(1);
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nc * nc * nz];
    let key = |p: &Vec3| -> (usize, usize, usize) {
        let f = |v: f64, n: usize| ((v / cell).floor().max(0.0) as usize).min(n - 1);
        (f(p.x + rc, nc), f(p.y + rc, nc), f(p.z - z0, nz))
    };
    let mut out: Vec<ParticleInit> = Vec::with_capacity(n);
    let max_attempts = 200 * n as u64 + 1000;
    let mut attempts = 0u64;
    while out.len() < n {
        attempts += 1;
        if attempts > max_attempts {
            return Err(RunError::Input(format!(
                "invalid fill.gas_fraction = {}: could not place {n} spheres without overlap (placed {}); allowed a smaller fraction",
                scene.fill.gas_fraction,
                out.len()
            )));
        }
        let (x, y) = rng.in_disk(rc);
        let z = z0 + (z1 - z0) * rng.uniform();
        let p = Vec3::new(x, y, z);
        let (i, j, k) = key(&p);
        let mut free = true;
        'search: for kk in k.saturating_sub(1)..=(k + 1).min(nz - 1) {
            for jj in j.saturating_sub(1)..=(j + 1).min(nc - 1) {
                for ii in i.saturating_sub(1)..=(i + 1).min(nc - 1) {
                    for &q in &grid[ii + nc * (jj + nc * kk)] {
                        if (out[q as usize].position - p).norm_squared() < 4.0 * r * r {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
        }
        if free {
            grid[i + nc * (j + nc * k)].push(out.len() as u32);
            out.push(ParticleInit::at_rest(p, r));
        }
    }
    Ok(out)
}

/// Kinetic energy per particle, J.
pub fn kinetic_per_particle(sim: &Simulation) -> f64 {
    let (kt, kr) = sim.kinetic_energy();
    (kt + kr) / sim.particles().len().max(1) as f64
}

/// The settling test's kinetic energy per particle, J: translational and rotational, over the
/// spheres whose centres lie more than `below_top` under the highest centre (all of them for
/// `below_top` = 0, when it equals [`kinetic_per_particle`]).
pub fn settling_energy(sim: &Simulation, below_top: f64) -> f64 {
    if below_top <= 0.0 {
        return kinetic_per_particle(sim);
    }
    let p = sim.particles();
    let top = p.pos.iter().map(|x| x.z).fold(f64::NEG_INFINITY, f64::max);
    let cut = top - below_top;
    let (mut e, mut n) = (0.0, 0usize);
    for k in 0..p.len() {
        if p.pos[k].z < cut {
            // The engine's own masses and inertias, as in `Simulation::kinetic_energy`.
            e += 0.5 * p.mass[k] * p.vel[k].norm_squared()
                + 0.5 / p.inv_inertia[k] * p.omega[k].norm_squared();
            n += 1;
        }
    }
    if n == 0 {
        kinetic_per_particle(sim)
    } else {
        e / n as f64
    }
}

/// The fastest motion of the column as a whole, m/s (≥ 0): the largest |⟨v_z⟩| over layers
/// `layer` thick from the plate (z = 0) up to `below_top` under the highest centre, each layer
/// with at least 10 spheres (0 with none). A column whose kinetic energy has fallen can still be
/// compacting as a whole, every layer moving down together, the faster the higher; or, just
/// after a stiffening has shrunk its overlaps, expanding, every layer moving up (on the paper's
/// column, 2.7 cm/s at 3–3.5 m, 0.1 s after the last stiffening).
pub fn layer_speed(sim: &Simulation, below_top: f64, layer: f64) -> f64 {
    let p = sim.particles();
    if p.is_empty() || layer.is_nan() || layer <= 0.0 {
        return 0.0;
    }
    let top = p.pos.iter().map(|x| x.z).fold(f64::NEG_INFINITY, f64::max) - below_top;
    if top.is_nan() || top <= 0.0 {
        return 0.0;
    }
    let n = (top / layer).ceil().max(1.0) as usize;
    let mut sum = vec![0.0; n];
    let mut count = vec![0usize; n];
    for (x, v) in p.pos.iter().zip(&p.vel) {
        if x.z >= 0.0 && x.z < top {
            let k = ((x.z / layer) as usize).min(n - 1);
            sum[k] += v.z;
            count[k] += 1;
        }
    }
    sum.iter()
        .zip(&count)
        .filter(|(_, &c)| c >= 10)
        .map(|(s, &c)| (s / c as f64).abs())
        .fold(0.0, f64::max)
}

/// One finished stage of the fill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageLog {
    /// Stage index (0: the gas).
    pub stage: u32,
    /// Normal stiffness, N/m.
    pub kn: f64,
    /// Time step, s.
    pub dt: f64,
    /// Simulated time at its start and end, s.
    pub t_start: f64,
    /// Simulated time at its end, s.
    pub t_end: f64,
    /// Kinetic energy per particle at its end, J.
    pub ke_per_particle: f64,
    /// The column's fastest layer, up or down, at its end ([`layer_speed`]), m/s.
    #[serde(default, alias = "sink_speed_m_s")]
    pub layer_speed_m_s: f64,
    /// Largest overlap at its end over the smaller radius.
    pub max_overlap_over_radius: f64,
    /// Wall-clock time spent in it, s.
    pub wall_time_s: f64,
}

/// Moves the simulation from `from` to the next stage `to`: Δt first (a smaller Δt is accepted
/// by the softer contact), then the stiffer contact, then the tangential springs rescaled so
/// that their forces carry over. Returns the elastic energy added by the switch, J.
pub fn stiffen(
    sim: &mut Simulation,
    scene: &Silo,
    from: crate::scene::FillStage,
    to: crate::scene::FillStage,
) -> Result<f64, RunError> {
    let e = sim.energy();
    let ratio = to.kn / from.kn;
    sim.set_time_step(to.dt)?;
    let mut mat = scene.fill_material();
    mat.kn = to.kn;
    sim.set_material(mat)?;
    sim.scale_tangential_history(1.0 / ratio)?;
    Ok(e.elastic_normal * (ratio - 1.0) + e.elastic_tangential * (1.0 / ratio - 1.0))
}

/// The settled packing's check (see the module doc): `fill.json`'s `report` and `run.json`'s
/// `fill`. A value undefined for the packing is None.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FillReport {
    /// Warnings about the packing, one sentence each.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// Height of the highest centre, m.
    pub column_top_m: f64,
    /// φ from the centres in a core away from the walls (None: the core is too small).
    pub bulk_phi: Option<f64>,
    /// The core's extent.
    pub bulk_region: Option<BulkRegion>,
    /// Contacts per sphere, 2 N_contacts / N.
    pub coordination_number: f64,
    /// Largest overlap over the smaller radius.
    pub max_overlap_over_radius: f64,
    /// The column's fastest layer, up or down, m/s.
    #[serde(default, alias = "sink_speed_m_s")]
    pub layer_speed_m_s: Option<f64>,
    /// Normal force on the plate over its area, Pa.
    pub bottom_pressure_pa: f64,
    /// Janssen's K, its saturation pressure and its pressure at the column's height, Pa.
    pub janssen_k: f64,
    pub janssen_saturation_pa: Option<f64>,
    pub janssen_pressure_pa: Option<f64>,
    /// Measured over Janssen's pressure.
    pub bottom_over_janssen: Option<f64>,
    /// The column's weight over the plate area, Pa, and the measured pressure over it.
    pub weight_over_area_pa: Option<f64>,
    pub bottom_over_weight: Option<f64>,
}

/// The core of the packing where the bulk φ is measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BulkRegion {
    /// Radius of the core, m.
    pub radius_m: f64,
    /// Its bottom and top, m.
    pub z_m: [f64; 2],
}

/// The settled packing's check (see the module doc). Computes the contacts once.
pub fn report(sim: &Simulation, scene: &Silo) -> FillReport {
    let p = sim.particles();
    let r = scene.particles.radius;
    let d = 2.0 * r;
    let rc = scene.container.radius;
    let n = p.len();
    let top = p.pos.iter().map(|x| x.z).fold(0.0, f64::max);
    // Bulk φ from the centres in a core away from every wall by 3 d, or by half the container
    // radius in a narrower one (counting centres is unbiased for a uniform packing; the boundary
    // error is a sphere volume per boundary cell).
    let margin = (3.0 * d).min(0.5 * rc);
    let (r_core, z_lo, z_hi) = (rc - margin, margin, top - margin);
    let vp = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let bulk_phi = if r_core > 0.5 * d && z_hi > z_lo + d {
        let inside = p
            .pos
            .iter()
            .filter(|x| x.z > z_lo && x.z < z_hi && x.x * x.x + x.y * x.y < r_core * r_core)
            .count();
        inside as f64 * vp / (std::f64::consts::PI * r_core * r_core * (z_hi - z_lo))
    } else {
        f64::NAN
    };
    let contacts = sim.contacts();
    let pair_contacts = contacts.iter().filter(|c| c.j >= 0).count();
    let plate_force: f64 = contacts
        .iter()
        .filter(|c| c.j == dem_core::Wall::silo(rc, 0.0)[0].kind_code())
        .map(|c| c.fn_mag)
        .sum();
    let area = std::f64::consts::PI * rc * rc;
    let mu = scene.material.friction;
    let k = scene
        .fill
        .janssen_k
        .unwrap_or_else(|| 1.0 - mu.atan().sin());
    let g = scene.gravity().norm();
    let rho_b = bulk_phi * scene.material.density;
    let (p_sat, lambda) = if mu > 0.0 {
        (rho_b * g * rc / (2.0 * mu * k), rc / (2.0 * mu * k))
    } else {
        (f64::INFINITY, f64::INFINITY)
    };
    // The column's weight over the plate area is the pressure without wall friction.
    let hydrostatic = n as f64 * scene.material.material().sphere_mass(r) * g / area;
    let janssen = if mu > 0.0 {
        p_sat * (1.0 - (-top / lambda).exp())
    } else {
        hydrostatic
    };
    let measured = plate_force / area;
    // A plate carrying more than the column's weight means the walls push the column down:
    // stress locked in by a stiffening the packing could not relax (measured: 8.8 times the
    // weight after five 2.5-fold stiffenings, results/paper_R09_fill_attempt/).
    let over_weight = measured / hydrostatic;
    let mut warnings = Vec::new();
    if over_weight > 1.05 {
        warnings.push(format!(
            "the plate carries {over_weight:.2} times the column's weight: stress locked in by the stiffening (the walls hold the column down)"
        ));
    }
    FillReport {
        warnings,
        column_top_m: top,
        bulk_phi: finite(bulk_phi),
        bulk_region: Some(BulkRegion {
            radius_m: r_core,
            z_m: [z_lo, z_hi],
        }),
        coordination_number: 2.0 * pair_contacts as f64 / n.max(1) as f64,
        max_overlap_over_radius: sim.max_overlap_ratio(),
        layer_speed_m_s: finite(layer_speed(sim, scene.fill.settle_below_top, 20.0 * r)),
        bottom_pressure_pa: measured,
        janssen_k: k,
        janssen_saturation_pa: finite(p_sat),
        janssen_pressure_pa: finite(janssen),
        bottom_over_janssen: finite(measured / janssen),
        weight_over_area_pa: finite(hydrostatic),
        bottom_over_weight: finite(measured / hydrostatic),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny(placement: &str, fraction: f64, speed: f64) -> Silo {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/tiny_R04.toml");
        let text = std::fs::read_to_string(path).unwrap().replace(
            "gas_fraction = 0.3\n",
            &format!(
                "gas_fraction = {fraction}\nplacement = \"{placement}\"\ngas_speed = {speed}\n"
            ),
        );
        Silo::from_toml(&text).unwrap()
    }

    /// The report warns when the plate carries more than the column's weight: one sphere pressed
    /// into the closed plate by δ = r/100 pushes it with k_n δ, 1e6 · 1.6e-4 = 156 N, against its
    /// weight m g = 0.12 · 10 = 1.2 N; resting on it (δ = m g / k_n), no warning.
    #[test]
    fn a_plate_carrying_more_than_the_weight_is_flagged() {
        let s = tiny("random", 0.3, 0.0);
        let r = s.particles.radius;
        let stages = s.fill_stages();
        let last = stages.len() as u32 - 1;
        let report_at = |depth: f64| {
            let cfg = super::super::engine_config(&s, Some(stages[last as usize]));
            let mut sim = Simulation::new(cfg, 1).unwrap();
            let at = ParticleInit::at_rest(Vec3::new(0.0, 0.05, r - depth), r);
            sim.add_particles_with(&[at], dem_core::OverlapPolicy::Allow)
                .unwrap();
            // One step builds the contact list the report reads.
            sim.step(1).unwrap();
            report(&sim, &s)
        };
        let m = s.material.material().sphere_mass(r);
        let g = s.gravity().norm();
        let pressed = report_at(0.01 * r);
        let w = &pressed.warnings;
        assert_eq!(w.len(), 1, "{pressed:?}");
        assert!(w[0].contains("locked in"), "{w:?}");
        let resting = report_at(m * g / s.material.kn);
        assert!(resting.warnings.is_empty(), "{resting:?}");
        assert!((resting.bottom_over_weight.unwrap() - 1.0).abs() < 1e-6);
    }

    /// The lattice gas: every sphere inside the cylinder and above the plate, no two overlapping
    /// (checked pair by pair), the count asked for, and a column as tall as the lattice spacing
    /// a = d (π / 6φ)^(1/3) makes it: full layers of the nodes that fit in the disk, one partial.
    #[test]
    fn the_lattice_gas_is_dense_free_of_overlaps_and_moving() {
        let s = tiny("lattice", 0.45, 0.5);
        let gas = granular_gas(&s, &mut Rng::new(7)).unwrap();
        let (n, r, rc) = (s.particles.count, s.particles.radius, s.container.radius);
        assert_eq!(gas.len(), n);
        for (i, a) in gas.iter().enumerate() {
            let p = a.position;
            assert!(
                (p.x * p.x + p.y * p.y).sqrt() + r <= rc,
                "sphere {i} outside the cylinder"
            );
            assert!(p.z >= r, "sphere {i} below the plate");
            assert!(
                (a.velocity.norm() - 0.5).abs() < 1e-12,
                "speed of sphere {i}"
            );
            for b in &gas[..i] {
                assert!((b.position - p).norm() >= 2.0 * r, "spheres overlap");
            }
        }
        let a = 2.0 * r * (std::f64::consts::PI / (6.0 * 0.45)).cbrt();
        let top = gas.iter().map(|g| g.position.z).fold(f64::MIN, f64::max);
        let layers = ((top - r) / a).round() + 1.0;
        let per_layer = gas.iter().filter(|g| g.position.z < r + 0.5 * a).count() as f64;
        assert_eq!(
            layers,
            (n as f64 / per_layer).ceil(),
            "layers of {per_layer} nodes"
        );
        // The mean velocity of random directions: |<v>| ~ 0.5/sqrt(3n) each axis; 5 sigma.
        let mean = gas.iter().map(|g| g.velocity).sum::<Vec3>() / n as f64;
        assert!(
            mean.norm() < 5.0 * 0.5 / (n as f64).sqrt(),
            "mean velocity {mean:?}"
        );
        // The same seed gives the same gas.
        assert_eq!(granular_gas(&s, &mut Rng::new(7)).unwrap(), gas);
    }

    /// The settling test leaves out the spheres within `below_top` of the highest: three spheres
    /// far apart, the top one fast; with a 0.5 m margin only the two deep ones count.
    #[test]
    fn the_settling_energy_leaves_out_the_top_layer() {
        let s = tiny("random", 0.3, 0.0);
        let cfg = dem_core::SceneConfig::new(s.material.material(), 1e-5);
        let mut sim = Simulation::new(cfg, 1).unwrap();
        let r = s.particles.radius;
        let at = |z: f64, vz: f64| ParticleInit {
            velocity: Vec3::new(0.0, 0.0, vz),
            ..ParticleInit::at_rest(Vec3::new(0.0, 0.0, z), r)
        };
        sim.add_particles(&[at(0.1, 0.1), at(0.3, 0.2), at(1.0, 3.0)])
            .unwrap();
        let m = sim.particles().mass[0];
        let deep = 0.5 * m * (0.1f64.powi(2) + 0.2f64.powi(2)) / 2.0;
        assert!((settling_energy(&sim, 0.5) - deep).abs() <= 1e-15 * deep);
        let all = 0.5 * m * (0.1f64.powi(2) + 0.2f64.powi(2) + 9.0) / 3.0;
        assert!((settling_energy(&sim, 0.0) - all).abs() <= 1e-12 * all);
        // A margin deeper than the column counts everything again (nothing would be left).
        assert_eq!(settling_energy(&sim, 5.0), settling_energy(&sim, 0.0));
    }

    /// The layer test sees a column moving as a whole either way: 12 spheres at z in
    /// [0.1, 0.16) m (in the first layer, 20 r_p = 0.3125 m thick for r = 1/64 m) rising
    /// at mean 0.03 m/s is caught like one sinking at 0.03 m/s; a layer of fewer than 10 is
    /// left out, and so is what lies within `below_top` of the highest sphere.
    #[test]
    fn the_layer_speed_sees_rising_and_sinking_layers() {
        let s = tiny("random", 0.3, 0.0);
        let r = s.particles.radius;
        let layer = 20.0 * r;
        let speed_of = |vz: &dyn Fn(usize) -> f64, extra: usize| {
            let cfg = dem_core::SceneConfig::new(s.material.material(), 1e-5);
            let mut sim = Simulation::new(cfg, 1).unwrap();
            let mut at: Vec<ParticleInit> = (0..12 + extra)
                .map(|k| {
                    let z = if k < 12 { 0.1 + 0.005 * k as f64 } else { 0.5 };
                    ParticleInit {
                        velocity: Vec3::new(0.0, 0.0, vz(k)),
                        ..ParticleInit::at_rest(Vec3::new(0.04 * k as f64 - 0.3, 0.0, z), r)
                    }
                })
                .collect();
            // The top sphere, 0.2 m above the rest: out of the test at below_top = 0.1 m.
            at.push(ParticleInit {
                velocity: Vec3::new(0.0, 0.0, -5.0),
                ..ParticleInit::at_rest(Vec3::new(0.0, 0.0, 0.7), r)
            });
            sim.add_particles(&at).unwrap();
            layer_speed(&sim, 0.1, layer)
        };
        // Mean +0.03 m/s, with a spread (alternately 0.01 and 0.05).
        let up = speed_of(&|k| if k % 2 == 0 { 0.01 } else { 0.05 }, 0);
        assert!((up - 0.03).abs() < 1e-15, "{up}");
        let down = speed_of(&|k| if k % 2 == 0 { -0.01 } else { -0.05 }, 0);
        assert!((down - 0.03).abs() < 1e-15, "{down}");
        // Three more at z = 0.5 m (a layer of 3 spheres, not counted) moving fast.
        let few = speed_of(&|k| if k < 12 { 0.0 } else { 1.0 }, 3);
        assert_eq!(few, 0.0);
    }

    #[test]
    fn a_fraction_beyond_the_placement_limit_is_refused_with_the_field() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/tiny_R04.toml");
        let text = std::fs::read_to_string(path).unwrap();
        for (placement, fraction, limit) in [("random", 0.45, "0.4"), ("lattice", 0.55, "0.5")] {
            let t = text.replace(
                "gas_fraction = 0.3\n",
                &format!("gas_fraction = {fraction}\nplacement = \"{placement}\"\n"),
            );
            let e = Silo::from_toml(&t).unwrap_err().to_string();
            assert!(e.contains("fill.gas_fraction") && e.contains(limit), "{e}");
        }
    }
}
