//! What the Rust side and the shaders must agree on: the codes written into GPU
//! buffers (test outcomes, cell colour modes, colour maps, volume kinds, "none") and
//! the colours both draw (object outcomes, the colour maps' coefficients).
//!
//! They are written here once. [`wgsl`] turns them into WGSL `const` declarations that
//! [`super::shader_source`] puts before every shader, and the legends and the CPU copy
//! of the colour maps read the same values, so the two sides cannot drift apart.

use super::gpu_types::NONE;
use super::{CellColour, ColourMap};

/// Bits of an object's test state that hold its outcome; the rest hold the index (+1)
/// of the event that first tested it.
pub const OUTCOME_BITS: u32 = 2;
/// Outcome code: tested and missed.
pub const OUTCOME_MISSED: u32 = 1;
/// Outcome code: intersected, but not the closest hit.
pub const OUTCOME_BEYOND: u32 = 2;
/// Outcome code: the closest hit.
pub const OUTCOME_CLOSEST: u32 = 3;

/// Volume kind: the candidate space of a cell (the box grown by a ball of radius r).
pub const VOLUME_CANDIDATE: u32 = 0;
/// Volume kind: the intersection space of the ray (a capsule of radius r).
pub const VOLUME_INTERSECTION: u32 = 1;

/// With a ray selected, the cells it did not visit are drawn at this fraction of the
/// cell opacity, so that its visited cells, candidate space and capsule read first.
pub const RECEDING_CELL_ALPHA: f32 = 0.12;

/// Colour of an object while no ray is selected.
pub const OBJECT_IDLE: [f32; 3] = [0.72, 0.74, 0.78];
/// Colour of an object the selected ray has not tested (yet).
pub const OBJECT_UNTESTED: [f32; 3] = [0.55, 0.57, 0.62];
/// Colour of the closest hit.
pub const OBJECT_CLOSEST: [f32; 3] = [0.15, 0.85, 0.25];
/// Colour of an object intersected beyond the closest hit.
pub const OBJECT_BEYOND: [f32; 3] = [0.95, 0.75, 0.1];
/// Colour of an object tested and missed.
pub const OBJECT_MISSED: [f32; 3] = [0.95, 0.25, 0.2];
/// Colour of the cell pinned in the inspector (unlike any colour-map colour).
pub const PINNED_CELL: [f32; 3] = [1.0, 0.3, 0.95];
/// `BoxInstance::ids.w` of the pinned cell's outline.
pub const OUTLINE_PINNED: u32 = 2;

/// Google's Turbo colour map (Mikhailov 2019) as a degree-5 polynomial fit: row k holds
/// the r, g, b coefficients of xᵏ.
pub const TURBO: [[f32; 3]; 6] = [
    [0.135_721_38, 0.091_402_61, 0.106_673_3],
    [4.615_392_6, 2.194_188_4, 12.641_946],
    [-42.660_32, 4.842_966_6, -60.582_05],
    [132.131_08, -14.185_033, 110.362_77],
    [-152.942_39, 4.277_298_6, -89.903_11],
    [59.286_38, 2.829_566, 27.348_25],
];

/// Matplotlib's viridis as a degree-6 polynomial fit (sRGB-encoded output): row k holds
/// the r, g, b coefficients of xᵏ.
pub const VIRIDIS: [[f32; 3]; 7] = [
    [0.277_727_3, 0.005_407_344, 0.334_099_8],
    [0.105_093_04, 1.404_613_5, 1.384_590_2],
    [-0.330_861_83, 0.214_847_56, 0.095_095_16],
    [-4.634_230_5, -5.799_101, -19.332_441],
    [6.228_27, 14.179_933, 56.690_55],
    [4.776_385, -13.745_145, -65.353_03],
    [-5.435_456, 4.645_852_6, 26.312_435],
];

impl CellColour {
    /// The code the shaders read (`frame.step.z`).
    pub const fn code(self) -> u32 {
        match self {
            CellColour::Depth => 0,
            CellColour::Occupancy => 1,
            CellColour::VisitOrder => 2,
        }
    }
}

impl ColourMap {
    /// The code the shaders read (`frame.heat.y`, as a float).
    pub const fn code(self) -> u32 {
        match self {
            ColourMap::Turbo => 0,
            ColourMap::Viridis => 1,
        }
    }
}

/// `map` at `x` in [0, 1] (clamped): the shaders' polynomial, in [0, 1] per channel.
pub fn colour_map(map: ColourMap, x: f32) -> [f32; 3] {
    let t = x.clamp(0.0, 1.0);
    let coefficients: &[[f32; 3]] = match map {
        ColourMap::Turbo => &TURBO,
        ColourMap::Viridis => &VIRIDIS,
    };
    let mut out = [0.0f32; 3];
    for (ch, o) in out.iter_mut().enumerate() {
        *o = coefficients
            .iter()
            .rev()
            .fold(0.0, |v, c| c[ch] + t * v)
            .clamp(0.0, 1.0);
    }
    out
}

/// A colour in [0, 1] as 8-bit channels, rounded.
pub fn rgb8(c: [f32; 3]) -> [u8; 3] {
    c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// The WGSL `const` declarations of everything above.
pub fn wgsl() -> String {
    let vec3 = |c: [f32; 3]| format!("vec3<f32>({:?}, {:?}, {:?})", c[0], c[1], c[2]);
    let mut out = String::from("// Generated from src/app/render/palette.rs.\n");
    let mut u32_const = |name: &str, v: u32| out.push_str(&format!("const {name}: u32 = {v}u;\n"));
    u32_const("NONE", NONE);
    u32_const("OUTCOME_BITS", OUTCOME_BITS);
    u32_const("OUTCOME_MASK", (1 << OUTCOME_BITS) - 1);
    u32_const("OUTCOME_MISSED", OUTCOME_MISSED);
    u32_const("OUTCOME_BEYOND", OUTCOME_BEYOND);
    u32_const("OUTCOME_CLOSEST", OUTCOME_CLOSEST);
    u32_const("VOLUME_CANDIDATE", VOLUME_CANDIDATE);
    u32_const("VOLUME_INTERSECTION", VOLUME_INTERSECTION);
    u32_const("CELL_COLOUR_DEPTH", CellColour::Depth.code());
    u32_const("CELL_COLOUR_OCCUPANCY", CellColour::Occupancy.code());
    u32_const("CELL_COLOUR_VISIT_ORDER", CellColour::VisitOrder.code());
    u32_const("COLOUR_MAP_VIRIDIS", ColourMap::Viridis.code());
    u32_const("OUTLINE_PINNED", OUTLINE_PINNED);
    out.push_str(&format!(
        "const RECEDING_CELL_ALPHA: f32 = {:?};\n",
        RECEDING_CELL_ALPHA
    ));
    for (name, c) in [
        ("OBJECT_IDLE", OBJECT_IDLE),
        ("OBJECT_UNTESTED", OBJECT_UNTESTED),
        ("OBJECT_CLOSEST", OBJECT_CLOSEST),
        ("OBJECT_BEYOND", OBJECT_BEYOND),
        ("OBJECT_MISSED", OBJECT_MISSED),
        ("PINNED_CELL", PINNED_CELL),
    ] {
        out.push_str(&format!("const {name}: vec3<f32> = {};\n", vec3(c)));
    }
    // Turbo as the shader evaluates it: dot((1, x, x², x³), lo) + dot((x⁴, x⁵), hi).
    for (ch, name) in ["R", "G", "B"].iter().enumerate() {
        let k = |i: usize| format!("{:?}", TURBO[i][ch]);
        out.push_str(&format!(
            "const TURBO_{name}_LO: vec4<f32> = vec4<f32>({}, {}, {}, {});\n",
            k(0),
            k(1),
            k(2),
            k(3)
        ));
        out.push_str(&format!(
            "const TURBO_{name}_HI: vec2<f32> = vec2<f32>({}, {});\n",
            k(4),
            k(5)
        ));
    }
    for (i, c) in VIRIDIS.iter().enumerate() {
        out.push_str(&format!("const VIRIDIS_C{i}: vec3<f32> = {};\n", vec3(*c)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_colour_maps_keep_their_end_colours() {
        // The polynomial fits at 0 and 1: turbo from near black to dark red, viridis from
        // dark purple to yellow.
        assert_eq!(rgb8(colour_map(ColourMap::Turbo, 0.0)), [35, 23, 27]);
        assert_eq!(rgb8(colour_map(ColourMap::Turbo, 1.0)), [144, 13, 0]);
        assert_eq!(rgb8(colour_map(ColourMap::Viridis, 0.0)), [71, 1, 85]);
        assert_eq!(rgb8(colour_map(ColourMap::Viridis, 1.0)), [252, 231, 33]);
    }

    #[test]
    fn the_wgsl_constants_carry_the_rust_values() {
        let w = wgsl();
        assert!(w.contains("const OUTCOME_CLOSEST: u32 = 3u;"));
        assert!(w.contains(&format!("const NONE: u32 = {NONE}u;")));
        assert!(w.contains("const OBJECT_CLOSEST: vec3<f32> = vec3<f32>(0.15, 0.85, 0.25);"));
        assert!(w.contains("const RECEDING_CELL_ALPHA: f32 = 0.12;"));
        assert!(
            w.contains("const VIRIDIS_C6: vec3<f32> = vec3<f32>(-5.435456, 4.6458526, 26.312435);")
        );
    }
}
