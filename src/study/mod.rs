//! Studies of the engine's numerics: error against run time over a ladder of time steps
//! ([`convergence`]) and a matrix of stiff and extreme cases ([`stability`]). Each writes CSV, PNG plots
//! (feature `plots`) and a Markdown report.

pub mod convergence;
pub mod impact;
pub mod plot;
pub mod stability;
