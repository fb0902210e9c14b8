//! STUB (being written by a helper).
/// Triangle parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleParams {
    pub n: usize,
    pub rho: f64,
    pub size_min: f64,
    pub size_max: f64,
    pub seed: u64,
}
