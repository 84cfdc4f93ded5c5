//! The paper's theory: closed forms (Eq. 2, 3, 6, 7), the exact mixture loss of Proposition 1's
//! proof and its constrained optimum, the scaling-law fit, the `check` comparison, and Eq. (7)'s
//! online update as a dynamical system with its alternative alignment targets (`online`).
pub mod check;
pub mod closed_form;
pub mod exact;
pub mod fit;
pub mod online;

pub use closed_form::{alpha_star, coverage_weights, eq7_step, power_weights, CoverageSolution};
pub use exact::{exact_loss, exact_optimum, Constraints};
pub use fit::{fit_power_law, fit_with_bootstrap, BootstrapFit, Fit};
