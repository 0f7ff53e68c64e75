//! Material parameters and what follows from them for each contact type.
//!
//! The normal law is the linear spring–dashpot F_n = k_n δ + γ_n δ̇ (Maza et al. 2013, Eq. 5).
//! For a target coefficient of restitution e the damping follows from the damped-oscillator
//! solution of the contact with reduced mass m_eff = m_i m_j / (m_i + m_j) (m_eff = m for a wall):
//!
//! ```text
//! γ_n = 2 √(m_eff k_n) · (−ln e) / √(π² + ln² e)          (damping ratio ζ = γ_n / 2√(m_eff k_n))
//! t_c = π / √(k_n/m_eff − (γ_n / 2 m_eff)²)               (duration of an unclipped contact)
//! ```
//!
//! e = 0 gives critical damping (ζ = 1): the contact never rebounds and has no finite t_c.
//! The tangential law uses k_t = (k_t/k_n) k_n and γ_t = (γ_t/γ_n) γ_n (paper: 2/7 and 1/3).
//!
//! Time-step check: an explicit integrator must resolve the contact. The step is refused when
//! Δt > t_c / [`MIN_STEPS_PER_CONTACT`] or when Δt exceeds [`CRITICAL_FRACTION`] of the stability
//! limit of the scheme for a damped oscillator, and a warning is given below
//! [`WARN_STEPS_PER_CONTACT`] steps per contact. The dashpot is evaluated with the velocity
//! extrapolated to the force evaluation (second order, [`crate::contact::normal`]); with
//! x_n the overlap and w = ω₀Δt the scheme is the recurrence
//! x_{n+1} − 2x_n + x_{n−1} + w² x_n + ζ w (3x_n − 4x_{n−1} + x_{n−2}) = 0, with characteristic
//! polynomial λ³ + (w² + 3ζw − 2)λ² + (1 − 4ζw)λ + ζw. A root leaves the unit circle through
//! λ = −1, where the polynomial is w² + 8ζw − 4, so the limit is
//! Δt_crit = (2/ω₀)(√(1 + 4ζ²) − 2ζ): the central-difference limit (2/ω₀)(√(1 + ζ²) − ζ)
//! (Belytschko & Hughes 1983) with the damping doubled, the price of the extrapolation. It binds
//! before t_c/10 for ζ ≳ 0.12 (e ≲ 0.69).
//!
//! With friction the tangential spring–dashpot is an explicit oscillator too: a tangential force
//! F at the contact point accelerates the relative surface velocity by F (1/m_i + 1/m_j)(1 + r²m/I)
//! = F / m_t with m_t = (2/7) m_eff for solid spheres, so it has ω_t = √(k_t/m_t) = ω₀ √(7 k_t / 2 k_n)
//! and β_t = γ_t / 2m_t. Its stability limit Δt_crit,t = 2/(√(ω_t² + 4β_t²) + 2β_t) (the same formula,
//! written so that k_t = 0 works) binds only for a stiff (k_t/k_n ≳ 0.5) or strongly damped
//! (γ_t/γ_n ≳ 1) spring; beyond it the tangential force chatters between ±μF_n and feeds energy
//! into the motion. The step is refused above [`CRITICAL_FRACTION`] of it
//! ([`check_tangential_time_step`]); no accuracy criterion is applied to it.

use crate::error::{check_positive, check_range, DemError, Result};
use std::f64::consts::PI;

/// Fewest steps per contact duration that are accepted (Δt ≤ t_c / 10).
pub const MIN_STEPS_PER_CONTACT: f64 = 10.0;
/// Below this many steps per contact a warning is issued (restitution error ≳ 1 %).
pub const WARN_STEPS_PER_CONTACT: f64 = 30.0;
/// Largest accepted fraction of the damped-oscillator stability limit Δt_crit.
pub const CRITICAL_FRACTION: f64 = 0.2;

/// Contact material shared by all particles and walls of a scene (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Particle density, kg/m³.
    pub density: f64,
    /// Normal spring stiffness k_n, N/m.
    pub kn: f64,
    /// Ratio of tangential to normal stiffness k_t/k_n (paper: 2/7).
    pub kt_over_kn: f64,
    /// Normal coefficient of restitution e ∈ [0, 1]; converted to γ_n per contact type.
    pub restitution: f64,
    /// Coulomb friction coefficient μ ≥ 0 (particle–particle and particle–wall). μ = 0 switches
    /// the tangential law off entirely: no history storage, no torques.
    pub friction: f64,
    /// Ratio of tangential to normal damping γ_t/γ_n (paper: 1/3).
    pub gamma_t_over_gamma_n: f64,
    /// Clip the normal force at zero (no attraction while the dashpot pulls at the end of a
    /// contact). Off by default: the unclipped linear law gives exactly the target restitution.
    pub clip_attraction: bool,
}

impl Material {
    /// The paper's steel beads (docs/physics.md, the paper scene): ρ = 7520 kg/m³, k_n = 1e8 N/m, k_t/k_n = 2/7,
    /// e = 0.9, μ = 0.5, γ_t/γ_n = 1/3, unclipped.
    pub fn paper() -> Self {
        Material {
            density: 7520.0,
            kn: 1e8,
            kt_over_kn: 2.0 / 7.0,
            restitution: 0.9,
            friction: 0.5,
            gamma_t_over_gamma_n: 1.0 / 3.0,
            clip_attraction: false,
        }
    }

    /// Validates every field; the error names the field, its value and the allowed range.
    pub fn validate(&self) -> Result<()> {
        check_positive("material.density", self.density)?;
        check_positive("material.kn", self.kn)?;
        check_range(
            "material.kt_over_kn",
            self.kt_over_kn,
            0.0,
            f64::INFINITY,
            "a finite number >= 0",
        )?;
        check_range(
            "material.restitution",
            self.restitution,
            0.0,
            1.0,
            "0 <= e <= 1",
        )?;
        check_range(
            "material.friction",
            self.friction,
            0.0,
            f64::INFINITY,
            "a finite number >= 0",
        )?;
        check_range(
            "material.gamma_t_over_gamma_n",
            self.gamma_t_over_gamma_n,
            0.0,
            f64::INFINITY,
            "a finite number >= 0",
        )?;
        Ok(())
    }

    /// Tangential stiffness k_t, N/m.
    pub fn kt(&self) -> f64 {
        self.kn * self.kt_over_kn
    }

    /// Whether the tangential (friction) law is active.
    pub fn has_friction(&self) -> bool {
        self.friction > 0.0
    }

    /// Mass of a sphere of radius `r` (m) made of this material, kg.
    pub fn sphere_mass(&self, r: f64) -> f64 {
        self.density * 4.0 / 3.0 * PI * r * r * r
    }

    /// [`Material::sphere_mass`] for a radius given as `field`, refusing a radius that is not
    /// finite and positive or whose mass or moment of inertia 2/5 m r² overflows or underflows.
    pub(crate) fn checked_sphere_mass(&self, field: &str, r: f64) -> Result<f64> {
        check_positive(field, r)?;
        let m = self.sphere_mass(r);
        let inertia = 0.4 * m * r * r;
        if m.is_finite() && m > 0.0 && inertia.is_finite() && inertia > 0.0 {
            Ok(m)
        } else {
            Err(DemError::invalid(
                field,
                r,
                format!(
                    "a radius whose mass and moment of inertia are finite and > 0 at density {} kg/m3",
                    self.density
                ),
            ))
        }
    }

    /// Damping ratio ζ = −ln e / √(π² + ln² e) for the target restitution (ζ = 1 for e = 0).
    pub fn damping_ratio(&self) -> f64 {
        damping_ratio(self.restitution)
    }

    /// Normal damping γ_n (kg/s) for a contact of reduced mass `m_eff` (kg).
    pub fn gamma_n(&self, m_eff: f64) -> f64 {
        2.0 * (m_eff * self.kn).sqrt() * self.damping_ratio()
    }

    /// The contact's time scales for reduced mass `m_eff` (kg).
    pub fn contact_times(&self, m_eff: f64) -> ContactTimes {
        ContactTimes::new(self.kn, self.gamma_n(m_eff), m_eff)
    }
}

/// ζ(e) = −ln e / √(π² + ln² e); ζ = 1 (critical) for e = 0.
pub fn damping_ratio(e: f64) -> f64 {
    if e <= 0.0 {
        1.0
    } else if e >= 1.0 {
        0.0
    } else {
        let l = -e.ln();
        l / (PI * PI + l * l).sqrt()
    }
}

/// Reduced mass of a pair, kg; `f64::INFINITY` stands for a fixed wall (then m_eff = m_i).
pub fn reduced_mass(m_i: f64, m_j: f64) -> f64 {
    if m_j.is_infinite() {
        m_i
    } else {
        m_i * m_j / (m_i + m_j)
    }
}

/// Time scales of one linear spring–dashpot contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactTimes {
    /// Reduced mass, kg.
    pub m_eff: f64,
    /// Normal damping γ_n, kg/s.
    pub gamma_n: f64,
    /// Undamped angular frequency ω₀ = √(k_n/m_eff), rad/s.
    pub omega0: f64,
    /// Damping ratio ζ = γ_n / (2 m_eff ω₀).
    pub zeta: f64,
    /// Contact duration t_c = π/ω_d (s) of an unclipped contact; `None` when ζ ≥ 1 (no rebound).
    pub t_c: Option<f64>,
    /// Stability limit of the explicit scheme, Δt_crit = (2/ω₀)(√(1+4ζ²) − 2ζ), s.
    pub dt_crit: f64,
}

impl ContactTimes {
    /// Time scales for stiffness `kn` (N/m), damping `gamma_n` (kg/s) and reduced mass `m_eff` (kg).
    pub fn new(kn: f64, gamma_n: f64, m_eff: f64) -> Self {
        let omega0 = (kn / m_eff).sqrt();
        let zeta = gamma_n / (2.0 * m_eff * omega0);
        let t_c = if zeta < 1.0 {
            Some(PI / (omega0 * (1.0 - zeta * zeta).sqrt()))
        } else {
            None
        };
        let dt_crit = 2.0 / omega0 * ((1.0 + 4.0 * zeta * zeta).sqrt() - 2.0 * zeta);
        ContactTimes {
            m_eff,
            gamma_n,
            omega0,
            zeta,
            t_c,
            dt_crit,
        }
    }

    /// Largest accepted time step for this contact, s.
    pub fn dt_max(&self) -> f64 {
        let by_stability = CRITICAL_FRACTION * self.dt_crit;
        match self.t_c {
            Some(tc) => (tc / MIN_STEPS_PER_CONTACT).min(by_stability),
            None => by_stability,
        }
    }

    /// Steps per contact duration at time step `dt` (infinite when there is no rebound).
    pub fn steps_per_contact(&self, dt: f64) -> f64 {
        self.t_c.map_or(f64::INFINITY, |tc| tc / dt)
    }
}

/// Stability of the tangential spring–dashpot of one contact type (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentialTimes {
    /// Effective mass of the contact point's tangential motion, m_t = (2/7) m_eff, kg.
    pub m_t: f64,
    /// Undamped angular frequency ω_t = √(k_t/m_t), rad/s (0 when k_t = 0).
    pub omega: f64,
    /// Damping rate β_t = γ_t / (2 m_t), 1/s.
    pub beta: f64,
    /// Stability limit Δt_crit,t = 2/(√(ω_t² + 4β_t²) + 2β_t), s (infinite without spring and
    /// dashpot).
    pub dt_crit: f64,
}

impl TangentialTimes {
    /// Largest accepted time step, [`CRITICAL_FRACTION`] Δt_crit,t, s.
    pub fn dt_max(&self) -> f64 {
        CRITICAL_FRACTION * self.dt_crit
    }
}

impl Material {
    /// Stability of the tangential spring of a contact of reduced mass `m_eff` (kg).
    pub fn tangential_times(&self, m_eff: f64) -> TangentialTimes {
        let m_t = 2.0 / 7.0 * m_eff;
        let omega = (self.kt() / m_t).sqrt();
        let beta = self.gamma_t_over_gamma_n * self.gamma_n(m_eff) / (2.0 * m_t);
        TangentialTimes {
            m_t,
            omega,
            beta,
            dt_crit: 2.0 / ((omega * omega + 4.0 * beta * beta).sqrt() + 2.0 * beta),
        }
    }
}

/// Checks `dt` against the tangential springs of each named contact type; refuses with
/// [`DemError::UnstableTimeStep`]. Returns the largest accepted Δt.
pub fn check_tangential_time_step(dt: f64, contacts: &[(&str, TangentialTimes)]) -> Result<f64> {
    check_positive("dt", dt)?;
    let mut dt_max = f64::INFINITY;
    for (name, tt) in contacts {
        let limit = tt.dt_max();
        if dt > limit || limit.is_nan() {
            return Err(DemError::UnstableTimeStep {
                dt,
                dt_max: limit,
                reason: format!(
                    "{name} tangential spring: omega_t = {:.4e} rad/s, beta_t = {:.4e} 1/s give the stability limit dt_crit = {:.4e} s, and dt must be <= {CRITICAL_FRACTION} * dt_crit; lower material.kt_over_kn or material.gamma_t_over_gamma_n, or the time step",
                    tt.omega, tt.beta, tt.dt_crit
                ),
            });
        }
        dt_max = dt_max.min(limit);
    }
    Ok(dt_max)
}

/// Outcome of a time-step check that passed.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeStepVerdict {
    /// The fewest steps per contact over the contact types checked.
    pub min_steps_per_contact: f64,
    /// Largest accepted Δt, s.
    pub dt_max: f64,
    /// A warning when the contact is resolved by fewer than [`WARN_STEPS_PER_CONTACT`] steps.
    pub warning: Option<String>,
}

/// Checks `dt` against each named contact type; refuses with [`DemError::UnstableTimeStep`].
pub fn check_time_step(dt: f64, contacts: &[(&str, ContactTimes)]) -> Result<TimeStepVerdict> {
    check_positive("dt", dt)?;
    let mut verdict = TimeStepVerdict {
        min_steps_per_contact: f64::INFINITY,
        dt_max: f64::INFINITY,
        warning: None,
    };
    for (name, ct) in contacts {
        let dt_max = ct.dt_max();
        // A NaN limit (from a degenerate contact) refuses too.
        if dt > dt_max || dt_max.is_nan() {
            let reason = match ct.t_c {
                Some(tc) if tc / MIN_STEPS_PER_CONTACT <= CRITICAL_FRACTION * ct.dt_crit => format!(
                    "{name} contact: t_c = {tc:.4e} s gives {:.1} steps per contact, at least {MIN_STEPS_PER_CONTACT} are required",
                    tc / dt
                ),
                // The damped oscillator's stability limit binds before the steps per contact.
                Some(tc) => format!(
                    "{name} contact: t_c = {tc:.4e} s gives {:.1} steps per contact, but at its damping (zeta = {:.3}) the stability limit is dt_crit = {:.4e} s and dt must be <= {CRITICAL_FRACTION} * dt_crit: at least {:.1} steps per contact",
                    tc / dt,
                    ct.zeta,
                    ct.dt_crit,
                    tc / dt_max
                ),
                None => format!(
                    "{name} contact is overdamped (zeta = {:.3}); dt must be <= {CRITICAL_FRACTION} * dt_crit = {CRITICAL_FRACTION} * {:.4e} s",
                    ct.zeta, ct.dt_crit
                ),
            };
            return Err(DemError::UnstableTimeStep { dt, dt_max, reason });
        }
        verdict.dt_max = verdict.dt_max.min(dt_max);
        let steps = ct.steps_per_contact(dt);
        if steps < verdict.min_steps_per_contact {
            verdict.min_steps_per_contact = steps;
        }
        if steps < WARN_STEPS_PER_CONTACT && verdict.warning.is_none() {
            verdict.warning = Some(format!(
                "{name} contact resolved by only {steps:.1} steps (t_c = {:.4e} s, dt = {dt:e} s); below {WARN_STEPS_PER_CONTACT} the restitution error exceeds ~1 %",
                ct.t_c.unwrap_or(f64::NAN)
            ));
        }
    }
    Ok(verdict)
}

/// Parameters of one contact type that the force kernels read (precomputed once per scene).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// Normal stiffness, N/m.
    pub kn: f64,
    /// Tangential stiffness, N/m.
    pub kt: f64,
    /// 1/k_t (0 when k_t = 0, so that the history stays zero), m/N.
    pub inv_kt: f64,
    /// Friction coefficient.
    pub mu: f64,
    /// γ_n / (2√(m_eff k_n)): multiply by 2√(m_eff k_n) to get γ_n for a given pair.
    pub zeta: f64,
    /// γ_t/γ_n.
    pub gamma_t_ratio: f64,
    /// Clip attractive normal force.
    pub clip: bool,
}

impl ContactLaw {
    /// The law used for every contact of a scene made of `m`.
    pub fn from_material(m: &Material) -> Self {
        let kt = m.kt();
        ContactLaw {
            kn: m.kn,
            kt,
            inv_kt: if kt > 0.0 { 1.0 / kt } else { 0.0 },
            mu: m.friction,
            zeta: m.damping_ratio(),
            gamma_t_ratio: m.gamma_t_over_gamma_n,
            clip: m.clip_attraction,
        }
    }

    /// γ_n for reduced mass `m_eff`, kg/s.
    #[inline]
    pub fn gamma_n(&self, m_eff: f64) -> f64 {
        2.0 * (m_eff * self.kn).sqrt() * self.zeta
    }
}

impl TryFrom<&Material> for ContactLaw {
    type Error = DemError;
    fn try_from(m: &Material) -> Result<Self> {
        m.validate()?;
        Ok(ContactLaw::from_material(m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_damping_values() {
        // docs/physics.md, the paper scene: particle–particle γ_n ≈ 164.3 kg/s, t_c ≈ 7.70e-5 s; wall γ_n ≈ 232.4 kg/s,
        // t_c ≈ 1.09e-4 s (stated to 4 significant figures there).
        let m = Material::paper();
        let mass = m.sphere_mass(1.0 / 64.0);
        assert!((mass - 0.120162).abs() < 1e-6, "mass {mass}");
        let pp = m.contact_times(reduced_mass(mass, mass));
        let pw = m.contact_times(reduced_mass(mass, f64::INFINITY));
        assert!((pp.gamma_n - 164.3).abs() < 0.05, "{}", pp.gamma_n);
        assert!((pw.gamma_n - 232.4).abs() < 0.05, "{}", pw.gamma_n);
        assert!((pp.t_c.unwrap() - 7.70e-5).abs() < 0.005e-5);
        assert!((pw.t_c.unwrap() - 1.09e-4).abs() < 0.005e-4);
        let v = check_time_step(1e-6, &[("particle-particle", pp), ("particle-wall", pw)]).unwrap();
        assert!(v.warning.is_none());
        assert!((v.min_steps_per_contact - 77.0).abs() < 0.5);
    }

    #[test]
    fn too_large_step_is_refused_with_reason() {
        let m = Material::paper();
        let mass = m.sphere_mass(1.0 / 64.0);
        let pp = m.contact_times(reduced_mass(mass, mass));
        let err = check_time_step(2e-5, &[("particle-particle", pp)]).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("dt = 2e-5") && msg.contains("particle-particle"),
            "{msg}"
        );
        let ok = check_time_step(5e-6, &[("particle-particle", pp)]).unwrap();
        assert!(ok.warning.is_some(), "15 steps per contact must warn");
    }

    #[test]
    fn a_step_refused_by_the_damped_limit_says_so() {
        // e = 0.3: ζ = −ln e / √(π² + ln² e) = 0.3579, Δt_crit = (2/ω₀)(√(1 + 4ζ²) − 2ζ) =
        // 1.028/ω₀ and t_c = π/(ω₀√(1 − ζ²)) = 3.364/ω₀, so 0.2 Δt_crit is t_c/16.36: a step of
        // t_c/12.8 passes the 10-steps rule and fails the stability limit, and the message must
        // say which.
        let mut m = Material::paper();
        m.restitution = 0.3;
        let mass = m.sphere_mass(1.0 / 64.0);
        let pp = m.contact_times(reduced_mass(mass, mass));
        let tc = pp.t_c.unwrap();
        let msg = check_time_step(tc / 12.8, &[("particle-particle", pp)])
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("12.8 steps per contact")
                && msg.contains("stability limit")
                && msg.contains("at least 16.4 steps per contact"),
            "{msg}"
        );
        assert!(check_time_step(tc / 16.5, &[("particle-particle", pp)]).is_ok());
    }

    #[test]
    fn critical_damping_has_no_contact_time() {
        let mut m = Material::paper();
        m.restitution = 0.0;
        let ct = m.contact_times(0.06);
        assert!(ct.t_c.is_none());
        assert!((ct.zeta - 1.0).abs() < 1e-15);
        // Δt_crit = (2/ω₀)(√5 − 2) for ζ = 1.
        assert!((ct.dt_crit - 2.0 / ct.omega0 * (5f64.sqrt() - 2.0)).abs() < 1e-18);
    }

    #[test]
    fn validation_names_field_value_and_range() {
        let mut m = Material::paper();
        m.restitution = 1.5;
        assert_eq!(
            m.validate().unwrap_err().to_string(),
            "invalid material.restitution = 1.5: allowed 0 <= e <= 1"
        );
        m.restitution = f64::NAN;
        assert!(m.validate().unwrap_err().to_string().contains("NaN"));
        let mut m = Material::paper();
        m.kn = -1.0;
        assert!(m
            .validate()
            .unwrap_err()
            .to_string()
            .contains("material.kn"));
    }
}
