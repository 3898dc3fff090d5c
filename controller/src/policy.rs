//! The control policy interface: u = pi(x; theta), with the
//! vector-Jacobian products that training needs.
//!
//! The VQC policy implements it; so can any differentiable policy (tests use
//! small classical ones). Every loop is generic over [`Policy`].

/// The gradient of w . u(x; theta) for a cotangent w on the controls.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyVjp {
    /// The controls u = pi(x; theta) (the forward pass that the VJP used).
    pub u: Vec<f64>,
    /// w^T du/dtheta, one entry per parameter.
    pub dtheta: Vec<f64>,
    /// w^T du/dx, one entry per plant state (zero for states not encoded).
    pub dx: Vec<f64>,
}

/// A differentiable, parametrised control policy.
///
/// Methods take `&mut self` so that a policy can own its scratch buffers and
/// its seeded random generator (finite-shot estimates).
pub trait Policy {
    /// Number of trainable parameters.
    fn n_params(&self) -> usize;
    /// Number of controls m.
    fn n_controls(&self) -> usize;
    /// u = pi(x; theta), always inside the control bounds.
    fn act(&mut self, x: &[f64], theta: &[f64]) -> Vec<f64>;
    /// u together with w^T du/dtheta and w^T du/dx (one backward sweep).
    fn vjp(&mut self, x: &[f64], theta: &[f64], w: &[f64]) -> PolicyVjp;
    /// Circuit executions (or policy evaluations) so far.
    fn executions(&self) -> u64;
}
