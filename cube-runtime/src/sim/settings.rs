//! The simulator's settings, with defaults and builders.

use super::SimError;

/// Simulator settings (Clarabel style: `SimSettings::default().dt(5e-4)`).
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// Time step (s). Default 1e-3.
    pub dt: f64,
    /// Contacts whose gap, now and predicted one step ahead without contact,
    /// is above this (m) are left out of the LCP (they are still checked
    /// after the solve). `f64::INFINITY` puts every contact in every LCP.
    /// Default 1e-2.
    pub contact_margin: f64,
    /// Fraction of a penetration removed per step, in (0, 1]. Default 0.2.
    pub penetration_recovery: f64,
    /// Pivot limit of one Lemke solve. Default 1000.
    pub max_pivots: usize,
    /// Accepted LCP residual `max(-w, -z, min(z, w))`, relative to
    /// `1 + max(-b)`. Default 1e-8 (the LCP rows are velocities [m/s, rad/s]
    /// and impulses).
    pub lcp_tolerance: f64,
    /// Diagonal added to the LCP matrix (relative to its largest diagonal)
    /// in the last of the [`LCP_ATTEMPTS`](super::LCP_ATTEMPTS) Lemke attempts. Default 1e-10.
    pub lcp_regularization: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            dt: 1e-3,
            contact_margin: 1e-2,
            penetration_recovery: 0.2,
            max_pivots: 1000,
            lcp_tolerance: 1e-8,
            lcp_regularization: 1e-10,
        }
    }
}

impl SimSettings {
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    pub fn contact_margin(mut self, margin: f64) -> Self {
        self.contact_margin = margin;
        self
    }

    pub fn penetration_recovery(mut self, fraction: f64) -> Self {
        self.penetration_recovery = fraction;
        self
    }

    pub fn max_pivots(mut self, pivots: usize) -> Self {
        self.max_pivots = pivots;
        self
    }

    pub fn lcp_tolerance(mut self, tol: f64) -> Self {
        self.lcp_tolerance = tol;
        self
    }

    pub fn lcp_regularization(mut self, eps: f64) -> Self {
        self.lcp_regularization = eps;
        self
    }

    /// Every field in its allowed range.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |name: &'static str, value: f64, allowed: &'static str| {
            Err(SimError::Settings {
                name,
                value,
                allowed,
            })
        };
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad("dt", self.dt, "(0, inf)");
        }
        if self.contact_margin.is_nan() || self.contact_margin < 0.0 {
            return bad("contact_margin", self.contact_margin, "[0, inf]");
        }
        if !(self.penetration_recovery > 0.0 && self.penetration_recovery <= 1.0) {
            return bad("penetration_recovery", self.penetration_recovery, "(0, 1]");
        }
        if self.max_pivots == 0 {
            return bad("max_pivots", 0.0, "[1, inf)");
        }
        if !(self.lcp_tolerance.is_finite() && self.lcp_tolerance > 0.0) {
            return bad("lcp_tolerance", self.lcp_tolerance, "(0, inf)");
        }
        if !(self.lcp_regularization.is_finite() && self.lcp_regularization > 0.0) {
            return bad("lcp_regularization", self.lcp_regularization, "(0, inf)");
        }
        Ok(())
    }
}
