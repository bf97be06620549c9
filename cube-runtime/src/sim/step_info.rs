//! What one step of the simulator reports.

use super::{MAX_BRAKES, MAX_CONTACTS};

/// What happened in one step.
#[derive(Clone, Copy, Debug)]
pub struct StepInfo {
    /// Time at the end of the step.
    pub time: f64,
    /// Lemke pivots over all solves of the step.
    pub lcp_pivots: usize,
    /// Size of the last LCP (4 per contact in it, 3 per engaged brake).
    pub lcp_size: usize,
    /// LCP solves (more than one when a left-out contact had to be added).
    pub lcp_solves: usize,
    /// Failed Lemke attempts before the one that succeeded (see the module
    /// docs: perturbed covering vector, tight tolerances, regularization).
    pub lcp_retries: usize,
    /// The LCP was solved only after regularization.
    pub regularized: bool,
    /// Bit `i`: contact `i` took part in the LCP.
    pub active: u64,
    /// Bit `i`: contact `i` carries a positive normal impulse.
    pub loaded: u64,
    pub(super) n_forces: usize,
    pub(super) forces: [f64; 2 * MAX_CONTACTS],
    pub(super) n_brakes: usize,
    pub(super) brake_torques: [f64; MAX_BRAKES],
}

impl StepInfo {
    pub(super) fn empty(n_contacts: usize, n_brakes: usize) -> Self {
        StepInfo {
            time: 0.0,
            lcp_pivots: 0,
            lcp_size: 0,
            lcp_solves: 0,
            lcp_retries: 0,
            regularized: false,
            active: 0,
            loaded: 0,
            n_forces: 2 * n_contacts,
            forces: [0.0; 2 * MAX_CONTACTS],
            n_brakes,
            brake_torques: [0.0; MAX_BRAKES],
        }
    }

    /// Mean brake torques over the step (impulse / dt) on the braked
    /// joints, in [`ModelInfo::brakes`](crate::ModelInfo::brakes) order; 0 for a brake at capacity 0.
    pub fn brake_torques(&self) -> &[f64] {
        &self.brake_torques[..self.n_brakes]
    }

    /// Mean contact forces over the step (impulse / dt), `(lt, ln)` per contact.
    pub fn contact_forces(&self) -> &[f64] {
        &self.forces[..self.n_forces]
    }

    pub fn is_active(&self, contact: usize) -> bool {
        contact < 64 && self.active & (1 << contact) != 0
    }

    pub fn is_loaded(&self, contact: usize) -> bool {
        contact < 64 && self.loaded & (1 << contact) != 0
    }

    pub fn n_active(&self) -> usize {
        self.active.count_ones() as usize
    }
}
