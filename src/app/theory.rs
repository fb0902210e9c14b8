//! The paper's closed forms for the built structure, as the panels show them.

use super::worker::Built;
use crate::engine::predict::PaperValues;

/// Theory for the current settings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Theory {
    /// E\[N_I\]: (lower, upper); equal for a value.
    pub n_i: Option<(f64, f64)>,
    /// E\[N_S\]: (lower, upper).
    pub n_s: Option<(f64, f64)>,
    /// The refinement level d = a/r the theory uses.
    pub d: Option<f64>,
    /// ρ and r of the model.
    pub rho_r: Option<(f64, f64)>,
}

impl Theory {
    /// The closed forms that apply to the built structure and the configuration it was
    /// built from ([`PaperValues::of`]: none for a SAH kd-tree, a BVH or a non-Poisson
    /// scene).
    pub fn of(built: Option<&Built>) -> Self {
        let Some(b) = built else {
            return Self::default();
        };
        let Some(p) = PaperValues::of(&b.scene, &b.config, &b.accel) else {
            return Self {
                rho_r: b.scene.model.map(|m| (m.rho, m.radius)),
                ..Self::default()
            };
        };
        let (rho, r, d) = p.params();
        Theory {
            n_i: Some(p.n_i()),
            n_s: Some(p.n_s()),
            d: Some(d),
            rho_r: Some((rho, r)),
        }
    }
}
