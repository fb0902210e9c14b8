//! The paper's closed forms (Szirmay-Kalos, Havran, Balázs & Szécsi, "On the Efficiency
//! of Ray-shooting Acceleration Schemes", §1 and §4–5), for spheres of radius `r` whose
//! centres form a Poisson process of intensity `ρ`.
//!
//! Notation: `a` is the edge of a (non-empty) cell, `d = a / r` the refinement level,
//! `s` the probability that an intersection test in a non-empty cell succeeds, `N_I` the
//! number of ray–object tests until the first hit and `N_S` the number of cells visited.
//! Every function names the equation it implements. Inputs are taken as given; only
//! [`report`] checks them, so the bare formulas stay usable for plots and sweeps.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// √3, the ratio of a cube's projected area along its diagonal to a face's area (§4.1).
const SQRT_3: f64 = 1.732_050_807_568_877_2;

// ---------------------------------------------------------------- §1 cost model

/// The running-time model of §1 (repeated in §6): `T = T_o + N_I · T_I + N_S · T_S`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CostModel {
    /// `T_o`: time to find the cell of the ray's origin.
    pub t_o: f64,
    /// `T_I`: time of one ray–object intersection test.
    pub t_i: f64,
    /// `T_S`: time of one step from a cell to the next.
    pub t_s: f64,
}

impl CostModel {
    /// Predicted time per ray, §1: `T = T_o + N_I · T_I + N_S · T_S`.
    pub fn predict(&self, n_i: f64, n_s: f64) -> f64 {
        self.t_o + n_i * self.t_i + n_s * self.t_s
    }
}

// ---------------------------------------------------------------- §4 intersections

/// `P(N_I = k)`, the geometric distribution of §4: `(1 − s)^{k−1} · s` for `k ≥ 1`
/// (the first `k − 1` tests fail, the `k`-th succeeds). Zero for `k = 0`.
pub fn n_i_pmf(k: u32, s: f64) -> f64 {
    if k == 0 {
        return 0.0;
    }
    (1.0 - s).powi(k as i32 - 1) * s
}

/// `E[N_I]` for success probability `s`, §4: `1 / s` (the mean of the geometric law).
pub fn expected_n_i(s: f64) -> f64 {
    1.0 / s
}

/// Lower bound of the uniform grid's success probability, §4.1, ray along a cell
/// diagonal: `r²π / (√3 a² + 6 a r + r²π)`.
pub fn grid_success_lower(a: f64, r: f64) -> f64 {
    let disc = r * r * PI;
    disc / (SQRT_3 * a * a + 6.0 * a * r + disc)
}

/// Upper bound of the uniform grid's success probability, §4.1, ray along a cell
/// axis: `r²π / (a² + 4 a r + r²π)`.
pub fn grid_success_upper(a: f64, r: f64) -> f64 {
    let disc = r * r * PI;
    disc / (a * a + 4.0 * a * r + disc)
}

/// Lower bound of `E[N_I]` for the uniform grid, §4.1, with `d = a / r`:
/// `(1/π) d² + (4/π) d + 1` (the reciprocal of [`grid_success_upper`]).
pub fn grid_n_i_lower(d: f64) -> f64 {
    d * d / PI + 4.0 * d / PI + 1.0
}

/// Upper bound of `E[N_I]` for the uniform grid, §4.1, with `d = a / r`:
/// `(√3/π) d² + (6/π) d + 1` (the reciprocal of [`grid_success_lower`]).
pub fn grid_n_i_upper(d: f64) -> f64 {
    SQRT_3 * d * d / PI + 6.0 * d / PI + 1.0
}

/// Lower bound of `E[N_I]` for an octree refined to cells of edge `a` wherever it is
/// non-empty, §4.2: the grid's `(1/π) d² + (4/π) d + 1`.
pub fn octree_n_i_lower(d: f64) -> f64 {
    grid_n_i_lower(d)
}

/// Upper bound of `E[N_I]` for an octree refined to cells of edge `a` wherever it is
/// non-empty, §4.2: the grid's `(√3/π) d² + (6/π) d + 1`.
pub fn octree_n_i_upper(d: f64) -> f64 {
    grid_n_i_upper(d)
}

/// Lower bound of the kd-tree's success probability for a cubic cell of edge `a`
/// fitted to its sphere, §4.3, ray along the diagonal: `r²π / (√3 a²)`.
pub fn kdtree_success_lower_for_cell(a: f64, r: f64) -> f64 {
    r * r * PI / (SQRT_3 * a * a)
}

/// Upper bound of the kd-tree's success probability for a cubic cell of edge `a`
/// fitted to its sphere, §4.3, ray along an axis: `r²π / a²`.
pub fn kdtree_success_upper_for_cell(a: f64, r: f64) -> f64 {
    r * r * PI / (a * a)
}

/// The kd-tree's exact success probability for a convex cell of edge `a` enclosing its
/// sphere, §4.3, by the integral-geometry ratio of surface areas: `4 r²π / (6 a²)`.
pub fn kdtree_success_for_cell(a: f64, r: f64) -> f64 {
    4.0 * r * r * PI / (6.0 * a * a)
}

/// Lower bound of the kd-tree's success probability, §4.3, with `a = 2r`: `π / (4√3)`.
pub fn kdtree_success_lower() -> f64 {
    PI / (4.0 * SQRT_3)
}

/// Upper bound of the kd-tree's success probability, §4.3, with `a = 2r`: `π / 4`.
pub fn kdtree_success_upper() -> f64 {
    PI / 4.0
}

/// The kd-tree's exact success probability, §4.3, with `a = 2r`: `4r²π / (6a²) = π / 6`.
pub fn kdtree_success() -> f64 {
    PI / 6.0
}

/// `E[N_I]` for the kd-tree, §4.3: `1 / s = 6 / π`.
pub fn kdtree_n_i() -> f64 {
    6.0 / PI
}

// ---------------------------------------------------------------- §5 cell steps

/// The distribution function of the ray length `t*` to the first hit, §5:
/// `Pr{t* < t} = 1 − e^{−ρ r²π t}` (the cylinder of radius `r` around the ray is empty).
pub fn ray_length_cdf(rho: f64, r: f64, t: f64) -> f64 {
    1.0 - (-rho * r * r * PI * t).exp()
}

/// The density of the ray length `t*`, §5: `p(t) = ρ r²π · e^{−ρ r²π t}`.
pub fn ray_length_pdf(rho: f64, r: f64, t: f64) -> f64 {
    let k = rho * r * r * PI;
    k * (-k * t).exp()
}

/// `E[t*]`, the mean free path of a ray, eq. (1) of §5: `1 / (ρ r²π)`.
pub fn mean_free_path(rho: f64, r: f64) -> f64 {
    1.0 / (rho * r * r * PI)
}

/// `E[N_S | t* = t]` for a uniform grid of cell edge `a`, §5.1: `t / a`.
pub fn grid_n_s_given_length(t: f64, a: f64) -> f64 {
    t / a
}

/// `E[N_S]` for a uniform grid, §5.1: `1 / (a ρ r²π)`.
pub fn grid_n_s(rho: f64, a: f64, r: f64) -> f64 {
    1.0 / (a * rho * r * r * PI)
}

/// `V_i`, the volume of sphere centres whose sphere meets an octree node of edge
/// `2^i a` (the node's Minkowski sum with a ball of radius `r`), §5.2, the equation
/// before (2): `(2^i a)³ + 6 (2^i a)² r + 3π (2^i a) r² + 4 r³π / 3`.
pub fn octree_node_volume(i: u32, a: f64, r: f64) -> f64 {
    let edge = 2f64.powi(i as i32) * a;
    edge.powi(3) + 6.0 * edge * edge * r + 3.0 * PI * edge * r * r + 4.0 * r.powi(3) * PI / 3.0
}

/// The probability that an octree `i`-boundary is saved (its node of edge `2^i a` is
/// empty and so never subdivided), eq. (2) of §5.2: `e^{−ρ V_i}`.
pub fn octree_boundary_saved(rho: f64, i: u32, a: f64, r: f64) -> f64 {
    (-rho * octree_node_volume(i, a, r)).exp()
}

/// `E[N_S^octree | t* = t]` for a ray crossing a node of `2^L` elementary cells, §5.2:
/// `2^L · (1 − Σ_{j=1..L} e^{−ρ V_j} / 2^j)`.
pub fn octree_n_s_given_levels(rho: f64, a: f64, r: f64, levels: u32) -> f64 {
    let saved: f64 = (1..=levels)
        .map(|j| octree_boundary_saved(rho, j, a, r) / 2f64.powi(j as i32))
        .sum();
    2f64.powi(levels as i32) * (1.0 - saved)
}

/// Lower bound of `E[N_S^octree | t* = t]`, §5.2, keeping the first term of the sum
/// as an upper bound on it: `(t / a)(1 − e^{−ρ V_1})`.
pub fn octree_n_s_given_length_lower(rho: f64, t: f64, a: f64, r: f64) -> f64 {
    t / a * (1.0 - octree_boundary_saved(rho, 1, a, r))
}

/// Upper bound of `E[N_S^octree | t* = t]`, §5.2, keeping only the first term of the
/// sum: `(t / a)(1 − e^{−ρ V_1} / 2)`.
pub fn octree_n_s_given_length_upper(rho: f64, t: f64, a: f64, r: f64) -> f64 {
    t / a * (1.0 - octree_boundary_saved(rho, 1, a, r) / 2.0)
}

/// Lower bound of `E[N_S^octree]`, §5.2: `(1 / (a ρ r²π)) (1 − e^{−ρ V_1})`.
///
/// The paper prints the factor as `1 / (a ρ² π)`; that is a typo. Integrating the
/// conditional bound `(t / a)(1 − e^{−ρ V_1})` against `t*`'s density gives
/// `E[t*] / a = 1 / (a ρ r²π)` by eq. (1), which is what this function uses.
pub fn octree_n_s_lower(rho: f64, a: f64, r: f64) -> f64 {
    grid_n_s(rho, a, r) * (1.0 - octree_boundary_saved(rho, 1, a, r))
}

/// Upper bound of `E[N_S^octree]`, §5.2: `(1 / (a ρ r²π)) (1 − e^{−ρ V_1} / 2)`.
///
/// Corrects the paper's typo `1 / (a ρ² π)` to `1 / (a ρ r²π)`, as in
/// [`octree_n_s_lower`].
pub fn octree_n_s_upper(rho: f64, a: f64, r: f64) -> f64 {
    grid_n_s(rho, a, r) * (1.0 - octree_boundary_saved(rho, 1, a, r) / 2.0)
}

/// Expected number of kd-tree cells in a region of volume `v`, §5.3: each of the `n`
/// Poisson spheres inserts 6 planes, so `Σ (6n + 1) Pr{n} = 6 ρ V + 1`.
pub fn kdtree_cells_in_volume(rho: f64, v: f64) -> f64 {
    6.0 * rho * v + 1.0
}

/// Edge of an average (roughly cubic) kd-tree cell, §5.3, from its volume `1 / (6ρ)`:
/// `1 / (6ρ)^{1/3}`.
pub fn kdtree_cell_edge(rho: f64) -> f64 {
    1.0 / (6.0 * rho).cbrt()
}

/// `E[N_S]` for the kd-tree, §5.3 (an approximation, not a bound): the mean free path
/// of eq. (1) over the average cell edge, `(6ρ)^{1/3} / (ρ r²π)`.
pub fn kdtree_n_s(rho: f64, r: f64) -> f64 {
    (6.0 * rho).cbrt() / (rho * r * r * PI)
}

// ---------------------------------------------------------------- report

/// Why theory values could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TheoryError {
    /// A model parameter is not a finite number above zero.
    #[error("theory parameter `{name}` must be a finite number > 0, got {value}")]
    InvalidParameter {
        /// The parameter: `rho`, `radius` or `d`.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The parameters are valid but a closed form is not a finite number at them.
    #[error("rho = {rho:?}, radius = {radius:?}, d = {d:?}: {quantity} is not a finite number at these values; expected smaller magnitudes")]
    OutOfRange {
        /// ρ.
        rho: f64,
        /// r.
        radius: f64,
        /// d.
        d: f64,
        /// The first quantity that is not finite, as `report`'s JSON names it.
        quantity: String,
    },
}

/// The JSON path of the first number of `v` that is not finite (serde writes those as
/// null).
fn first_non_finite(v: &serde_json::Value, path: &str) -> Option<String> {
    match v {
        serde_json::Value::Null => Some(path.to_string()),
        serde_json::Value::Number(n) if !n.as_f64().is_some_and(f64::is_finite) => {
            Some(path.to_string())
        }
        serde_json::Value::Object(m) => m.iter().find_map(|(k, x)| {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            first_non_finite(x, &p)
        }),
        _ => None,
    }
}

/// Uniform-grid predictions (§4.1, §5.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridTheory {
    /// Lower bound of `s`, §4.1.
    pub success_lower: f64,
    /// Upper bound of `s`, §4.1.
    pub success_upper: f64,
    /// Lower bound of `E[N_I]`, §4.1.
    pub n_i_lower: f64,
    /// Upper bound of `E[N_I]`, §4.1.
    pub n_i_upper: f64,
    /// `E[N_S]`, §5.1.
    pub n_s: f64,
}

/// Octree predictions (§4.2, §5.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OctreeTheory {
    /// Lower bound of `E[N_I]`, §4.2.
    pub n_i_lower: f64,
    /// Upper bound of `E[N_I]`, §4.2.
    pub n_i_upper: f64,
    /// Lower bound of `E[N_S]`, §5.2 (typo corrected).
    pub n_s_lower: f64,
    /// Upper bound of `E[N_S]`, §5.2 (typo corrected).
    pub n_s_upper: f64,
}

/// kd-tree predictions (§4.3, §5.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KdTreeTheory {
    /// Exact `s = π/6`, §4.3.
    pub success: f64,
    /// Lower bound `π/(4√3)`, §4.3.
    pub success_lower: f64,
    /// Upper bound `π/4`, §4.3.
    pub success_upper: f64,
    /// `E[N_I] = 6/π`, §4.3.
    pub n_i: f64,
    /// Approximate `E[N_S]`, §5.3.
    pub n_s: f64,
}

/// Every prediction of §4–5 for one parameter set. Its JSON form is a fixed schema:
/// `rho, radius, d, cell_size, mean_free_path, grid{..}, octree{..}, kdtree{..}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TheoryReport {
    /// Intensity ρ of the sphere centres.
    pub rho: f64,
    /// Sphere radius r.
    pub radius: f64,
    /// Refinement level d = a / r.
    pub d: f64,
    /// Cell edge a = d · r of the grid and of the octree's finest cells.
    pub cell_size: f64,
    /// `E[t*]`, eq. (1).
    pub mean_free_path: f64,
    /// Uniform grid.
    pub grid: GridTheory,
    /// Octree.
    pub octree: OctreeTheory,
    /// kd-tree.
    pub kdtree: KdTreeTheory,
}

/// Checks that `value` is finite and above zero.
fn positive(name: &'static str, value: f64) -> Result<f64, TheoryError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(TheoryError::InvalidParameter { name, value })
    }
}

/// All predictions for intensity `rho`, radius `radius` and refinement level `d`.
/// Each input must be finite and > 0.
pub fn report(rho: f64, radius: f64, d: f64) -> Result<TheoryReport, TheoryError> {
    let rho = positive("rho", rho)?;
    let r = positive("radius", radius)?;
    let d = positive("d", d)?;
    let a = d * r;
    let report = TheoryReport {
        rho,
        radius: r,
        d,
        cell_size: a,
        mean_free_path: mean_free_path(rho, r),
        grid: GridTheory {
            success_lower: grid_success_lower(a, r),
            success_upper: grid_success_upper(a, r),
            n_i_lower: grid_n_i_lower(d),
            n_i_upper: grid_n_i_upper(d),
            n_s: grid_n_s(rho, a, r),
        },
        octree: OctreeTheory {
            n_i_lower: octree_n_i_lower(d),
            n_i_upper: octree_n_i_upper(d),
            n_s_lower: octree_n_s_lower(rho, a, r),
            n_s_upper: octree_n_s_upper(rho, a, r),
        },
        kdtree: KdTreeTheory {
            success: kdtree_success(),
            success_lower: kdtree_success_lower(),
            success_upper: kdtree_success_upper(),
            n_i: kdtree_n_i(),
            n_s: kdtree_n_s(rho, r),
        },
    };
    // Every closed form at these values, or the first that overflows.
    let json = serde_json::to_value(&report).unwrap_or(serde_json::Value::Null);
    match first_non_finite(&json, "") {
        Some(quantity) => Err(TheoryError::OutOfRange {
            rho,
            radius: r,
            d,
            quantity,
        }),
        None => Ok(report),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative agreement to 1e-9.
    #[track_caller]
    fn close(got: f64, want: f64) {
        let tol = 1e-9 * want.abs().max(1e-300);
        assert!((got - want).abs() <= tol, "got {got:.17}, want {want:.17}");
    }

    // The running example: ρ = 0.05, r = 1, d = 2, so a = 2.

    #[test]
    fn grid_success_bounds_by_hand() {
        // Lower: π / (√3·4 + 6·2·1 + π) = π / (6.928203230275509 + 12 + 3.141592653589793)
        //      = 3.141592653589793 / 22.0697958838653 = 0.14234806112939796
        close(grid_success_lower(2.0, 1.0), 0.142_348_061_129_397_96);
        // Upper: π / (4 + 8 + π) = 3.141592653589793 / 15.141592653589793 = 0.2074809912975026
        close(grid_success_upper(2.0, 1.0), 0.207_480_991_297_502_6);
        // Only a / r matters: a = 6, r = 3 gives the same.
        close(grid_success_upper(6.0, 3.0), 0.207_480_991_297_502_6);
    }

    #[test]
    fn grid_and_octree_n_i_bounds_by_hand() {
        // Lower: 4/π + 8/π + 1 = 12/π + 1 = 3.819718634205488 + 1 = 4.819718634205488
        close(grid_n_i_lower(2.0), 4.819_718_634_205_488);
        // Upper: 4√3/π + 12/π + 1 = 18.928203230275509/π + 1 = 6.025034215892656 + 1
        close(grid_n_i_upper(2.0), 7.025_034_215_892_656);
        close(octree_n_i_lower(2.0), 4.819_718_634_205_488);
        close(octree_n_i_upper(2.0), 7.025_034_215_892_656);
        // E[N_I] = 1/s: the N_I bounds are the reciprocals of the s bounds (§4).
        close(
            grid_n_i_lower(2.0),
            expected_n_i(grid_success_upper(2.0, 1.0)),
        );
        close(
            grid_n_i_upper(2.0),
            expected_n_i(grid_success_lower(2.0, 1.0)),
        );
        // d = 0: cells vanish, the candidate space is the intersection space, one test.
        close(grid_n_i_lower(0.0), 1.0);
    }

    #[test]
    fn kdtree_constants_by_hand() {
        // π/6 = 0.5235987755982988; π/(4√3) = 3.141592653589793/6.928203230275509
        close(kdtree_success(), 0.523_598_775_598_298_8);
        close(kdtree_success_lower(), 0.453_449_841_058_554_46);
        close(kdtree_success_upper(), 0.25 * PI); // π/4 = 0.7853981633974483
                                                  // 6/π = 1.909859317102744
        close(kdtree_n_i(), 1.909_859_317_102_744);
        // The general forms at a = 2r: r²π/(√3·4r²), r²π/(4r²), 4r²π/(24r²).
        close(
            kdtree_success_lower_for_cell(3.0, 1.5),
            kdtree_success_lower(),
        );
        close(
            kdtree_success_upper_for_cell(3.0, 1.5),
            kdtree_success_upper(),
        );
        close(kdtree_success_for_cell(3.0, 1.5), kdtree_success());
    }

    #[test]
    fn mean_free_path_and_ray_length_law_by_hand() {
        // 1/(0.05 · π · 1) = 20/π = 6.366197723675814
        close(mean_free_path(0.05, 1.0), 6.366_197_723_675_814);
        // r = 2: 1/(0.05 · 4π) = 5/π = 1.5915494309189535
        close(mean_free_path(0.05, 2.0), 1.591_549_430_918_953_5);
        // At t = E[t*], ρr²πt = 1: cdf = 1 − 1/e = 0.6321205588285577,
        // pdf = 0.05π · e^{−1} = 0.15707963267948966 · 0.36787944117144233 = 0.05778636748954608
        close(
            ray_length_cdf(0.05, 1.0, 20.0 / PI),
            0.632_120_558_828_557_7,
        );
        close(
            ray_length_pdf(0.05, 1.0, 20.0 / PI),
            0.057_786_367_489_546_08,
        );
    }

    #[test]
    fn grid_n_s_by_hand() {
        // 1/(a ρ r² π) = 1/(2 · 0.05 · 1 · π) = 10/π = 3.183098861837907
        close(grid_n_s(0.05, 2.0, 1.0), 3.183_098_861_837_907);
        // It is E[t*]/a, the integral of t/a against the density (§5.1).
        close(
            grid_n_s(0.05, 2.0, 1.0),
            grid_n_s_given_length(mean_free_path(0.05, 1.0), 2.0),
        );
    }

    #[test]
    fn octree_volume_and_n_s_bounds_by_hand() {
        // V_1 with a = 2, r = 1: edge 4 → 64 + 6·16 + 3π·4 + 4π/3 = 160 + 40π/3
        //     = 160 + 41.88790204786391 = 201.8879020478639
        close(octree_node_volume(1, 2.0, 1.0), 201.887_902_047_863_9);
        // V_0 = 8 + 24 + 6π + 4π/3 = 32 + 22π/3 = 55.03834612632515
        close(octree_node_volume(0, 2.0, 1.0), 55.038_346_126_325_15);
        // ρV_1 = 10.094395102393195, e^{−ρV_1} = 4.131044838788243e-05
        close(
            octree_boundary_saved(0.05, 1, 2.0, 1.0),
            4.131_044_838_788_243e-5,
        );
        // Lower: (10/π)(1 − 4.131044838788243e-05) = 3.1829673665966616
        close(octree_n_s_lower(0.05, 2.0, 1.0), 3.182_967_366_596_661_6);
        // Upper: (10/π)(1 − 2.0655224193941215e-05) = 3.183033114217284
        close(octree_n_s_upper(0.05, 2.0, 1.0), 3.183_033_114_217_284);

        // A sparse case where the exponentials matter: ρ = 0.01, a = 0.5, r = 0.5.
        // V_1: edge 1 → 1 + 6·0.5 + 3π·0.25 + 4π·0.125/3 = 4 + 11π/12 = 6.879793265790644
        close(octree_node_volume(1, 0.5, 0.5), 6.879_793_265_790_644);
        // e^{−0.06879793265790644} = 0.9335152939754631
        // 1/(aρr²π) = 1/(0.5 · 0.01 · 0.25 · π) = 800/π = 254.64790894703253
        // Lower: 254.64790894703253 · 0.0664847060245369 = 16.930191366106506
        close(octree_n_s_lower(0.01, 0.5, 0.5), 16.930_191_366_106_506);
        // Upper: 254.64790894703253 · (1 − 0.46675764698773155) = 135.78905015656954
        close(octree_n_s_upper(0.01, 0.5, 0.5), 135.789_050_156_569_54);
    }

    #[test]
    fn octree_conditional_sum_by_hand_and_within_its_bounds() {
        let (rho, a, r) = (0.01, 0.5, 0.5);
        // L = 1: 2 (1 − e^{−ρV_1}/2) = 2 − 0.9335152939754631 = 1.0664847060245369
        close(octree_n_s_given_levels(rho, a, r, 1), 1.066_484_706_024_537);
        // L = 2: V_2 (edge 2) = 8 + 6·4·0.5 + 3π·2·0.25 + π/6
        //      = 8 + 12 + 1.5π + π/6 = 20 + 5π/3 = 25.235987755982986
        close(octree_node_volume(2, a, r), 25.235_987_755_982_986);
        // e^{−0.25235987755982986} = 0.7769650754543872
        // 4 (1 − 0.9335152939754631/2 − 0.7769650754543872/4)
        //   = 4 − 1.8670305879509262 − 0.7769650754543872 = 1.3560043365946868
        close(
            octree_n_s_given_levels(rho, a, r, 2),
            1.356_004_336_594_686_8,
        );
        // L = 0 is a single cell.
        close(octree_n_s_given_levels(rho, a, r, 0), 1.0);
        // The §5.2 bounds with t = 2^L a hold for every L.
        for levels in 1..12 {
            let t = 2f64.powi(levels as i32) * a;
            let e = octree_n_s_given_levels(rho, a, r, levels);
            assert!(octree_n_s_given_length_lower(rho, t, a, r) <= e + 1e-12);
            assert!(e <= octree_n_s_given_length_upper(rho, t, a, r) + 1e-12);
        }
        // The bound at L = 1 is attained: (t/a)(1 − e^{−ρV_1}/2) with t/a = 2.
        close(
            octree_n_s_given_length_upper(rho, 2.0 * a, a, r),
            1.066_484_706_024_537,
        );
    }

    #[test]
    fn kdtree_n_s_and_cells_by_hand() {
        // (6 · 0.05)^{1/3} = 0.3^{1/3} = 0.6694329500821248; / (0.05π) = · 6.366197723675814
        //   = 4.261742522966692
        close(kdtree_n_s(0.05, 1.0), 4.261_742_522_966_692);
        // Edge 1/0.6694329500821248 = 1.4938015821857216
        close(kdtree_cell_edge(0.05), 1.493_801_582_185_721_6);
        // 6 · 0.05 · 100 + 1 = 31
        close(kdtree_cells_in_volume(0.05, 100.0), 31.0);
        // E[N_S] = E[t*] / edge.
        close(
            kdtree_n_s(0.05, 1.0),
            mean_free_path(0.05, 1.0) / kdtree_cell_edge(0.05),
        );
    }

    #[test]
    fn geometric_pmf_by_hand() {
        // s = 0.25: P(1) = 0.25, P(2) = 0.75 · 0.25 = 0.1875, P(3) = 0.5625 · 0.25 = 0.140625
        close(n_i_pmf(1, 0.25), 0.25);
        close(n_i_pmf(2, 0.25), 0.1875);
        close(n_i_pmf(3, 0.25), 0.140_625);
        assert_eq!(n_i_pmf(0, 0.25), 0.0);
        // It sums to 1 and its mean is 1/s = 4 (tail past k = 400 is below 1e-49).
        let total: f64 = (1..400).map(|k| n_i_pmf(k, 0.25)).sum();
        let mean: f64 = (1..400).map(|k| k as f64 * n_i_pmf(k, 0.25)).sum();
        close(total, 1.0);
        close(mean, 4.0);
        close(expected_n_i(0.25), 4.0);
    }

    #[test]
    fn cost_model_by_hand() {
        let m = CostModel {
            t_o: 10.0,
            t_i: 3.0,
            t_s: 0.5,
        };
        // 10 + 4.8 · 3 + 20 · 0.5 = 10 + 14.4 + 10 = 34.4
        close(m.predict(4.8, 20.0), 34.4);
    }

    #[test]
    fn report_values_and_json_keys() {
        let rep = report(0.05, 1.0, 2.0).expect("valid parameters");
        close(rep.cell_size, 2.0);
        close(rep.mean_free_path, 6.366_197_723_675_814);
        close(rep.grid.success_lower, 0.142_348_061_129_397_96);
        close(rep.grid.success_upper, 0.207_480_991_297_502_6);
        close(rep.grid.n_i_lower, 4.819_718_634_205_488);
        close(rep.grid.n_i_upper, 7.025_034_215_892_656);
        close(rep.grid.n_s, 3.183_098_861_837_907);
        close(rep.octree.n_i_lower, 4.819_718_634_205_488);
        close(rep.octree.n_i_upper, 7.025_034_215_892_656);
        close(rep.octree.n_s_lower, 3.182_967_366_596_661_6);
        close(rep.octree.n_s_upper, 3.183_033_114_217_284);
        close(rep.kdtree.success, 0.523_598_775_598_298_8);
        close(rep.kdtree.success_lower, 0.453_449_841_058_554_46);
        close(rep.kdtree.success_upper, 0.25 * PI);
        close(rep.kdtree.n_i, 1.909_859_317_102_744);
        close(rep.kdtree.n_s, 4.261_742_522_966_692);

        let json = serde_json::to_value(&rep).expect("serialise");
        let keys = |v: &serde_json::Value| -> Vec<String> {
            let mut k: Vec<String> = v.as_object().expect("an object").keys().cloned().collect();
            k.sort();
            k
        };
        let sorted = |k: &[&str]| -> Vec<String> {
            let mut k: Vec<String> = k.iter().map(|s| s.to_string()).collect();
            k.sort();
            k
        };
        assert_eq!(
            keys(&json),
            sorted(&[
                "rho",
                "radius",
                "d",
                "cell_size",
                "mean_free_path",
                "grid",
                "octree",
                "kdtree"
            ])
        );
        assert_eq!(
            keys(&json["grid"]),
            sorted(&[
                "success_lower",
                "success_upper",
                "n_i_lower",
                "n_i_upper",
                "n_s"
            ])
        );
        assert_eq!(
            keys(&json["octree"]),
            sorted(&["n_i_lower", "n_i_upper", "n_s_lower", "n_s_upper"])
        );
        assert_eq!(
            keys(&json["kdtree"]),
            sorted(&["success", "success_lower", "success_upper", "n_i", "n_s"])
        );
        let back: TheoryReport = serde_json::from_value(json).expect("round trip");
        assert_eq!(back, rep);
    }

    #[test]
    fn report_rejects_bad_parameters() {
        for (rho, r, d, name) in [
            (0.0, 1.0, 2.0, "rho"),
            (-0.1, 1.0, 2.0, "rho"),
            (f64::NAN, 1.0, 2.0, "rho"),
            (0.05, f64::INFINITY, 2.0, "radius"),
            (0.05, 0.0, 2.0, "radius"),
            (0.05, 1.0, -2.0, "d"),
            (0.05, 1.0, f64::NAN, "d"),
        ] {
            let err = report(rho, r, d).expect_err("invalid");
            let TheoryError::InvalidParameter { name: got, .. } = &err else {
                panic!("{err}");
            };
            assert_eq!(*got, name);
            let msg = err.to_string();
            assert!(
                msg.contains(name) && msg.contains("finite number > 0"),
                "{msg}"
            );
        }
    }

    /// Valid parameters at which a closed form overflows are refused, naming it.
    #[test]
    fn overflowing_closed_forms_are_refused() {
        for (rho, r, d) in [(1e300, 1e300, 2.0), (1e-300, 1e-300, 1e300)] {
            let err = report(rho, r, d).expect_err("out of range");
            assert!(matches!(err, TheoryError::OutOfRange { .. }), "{err}");
            assert!(err.to_string().contains("is not a finite number"), "{err}");
        }
        assert!(report(0.05, 1.0, 2.0).is_ok());
    }
}
