//! What a frame of the 3D view shows: layers, cell colours, colour map, heatmap and
//! camera.

use super::*;

/// Which leaves are drawn as wireframes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CellFilter {
    /// None.
    Off,
    /// Every leaf.
    All,
    /// Leaves holding objects.
    #[default]
    NonEmpty,
    /// Only the leaves the selected ray visits.
    Visited,
}

/// How leaf wireframes are coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CellColour {
    /// By depth in the tree.
    #[default]
    Depth,
    /// By the number of objects (log scale).
    Occupancy,
    /// By the order in which the selected ray visits them.
    VisitOrder,
}

/// Whether leaves shown as `cells` and coloured by `colour` are drawn as the
/// subdivision's wireframe ([`draw_data::WireDraw`]) instead of one box per leaf: every
/// leaf, by depth. The app and headless renders ask for the wireframe only then.
pub fn draws_wireframe(cells: CellFilter, colour: CellColour) -> bool {
    cells == CellFilter::All && colour == CellColour::Depth
}

/// The list of cells a frame draws as lines, as the renderer picks it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CellList {
    /// None (or only the selected ray's visited cells, drawn apart).
    #[default]
    None,
    /// The subdivision's wireframe: split rectangles and segments.
    Wireframe,
    /// Every leaf's box.
    All,
    /// The boxes of the leaves that hold objects.
    NonEmpty,
}

impl CellList {
    /// The list for `cells` coloured by `colour`; `wireframe`: whether the structure's
    /// wireframe is at hand (every leaf by depth is then drawn from it).
    pub fn of(cells: CellFilter, colour: CellColour, wireframe: bool) -> Self {
        match cells {
            CellFilter::Off | CellFilter::Visited => Self::None,
            CellFilter::All if wireframe && draws_wireframe(cells, colour) => Self::Wireframe,
            CellFilter::All => Self::All,
            CellFilter::NonEmpty => Self::NonEmpty,
        }
    }
}

/// The colour map of the heatmap.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ColourMap {
    /// Google's Turbo.
    #[default]
    Turbo,
    /// Matplotlib's viridis.
    Viridis,
}

/// Which layers are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Layers {
    /// Spheres and meshes.
    pub objects: bool,
    /// With a ray selected, draw only the objects it tested (so far).
    pub tested_only: bool,
    /// Leaf wireframes (see [`CellFilter`]).
    pub cells: CellFilter,
    /// Visited cells, filled and outlined in traversal order.
    pub visited_cells: bool,
    /// The selected ray's line with its origin and hit markers.
    pub ray: bool,
    /// Candidate space of the visited non-empty cells.
    pub candidate_space: bool,
    /// Intersection space of the ray.
    pub intersection_space: bool,
}

impl Layers {
    /// Whether only the tested objects are drawn: with [`Layers::tested_only`] and a
    /// ray selected. The renderer and the visible set decide by this.
    pub fn only_tested(&self, ray_selected: bool) -> bool {
        self.tested_only && ray_selected
    }

    /// Whether the other cells recede (drawn at a fraction of their opacity): with a
    /// ray selected and one of its layers shown (its line, its visited cells, its
    /// candidate or intersection space), so that those read first. With none of them
    /// shown, nothing of the ray is drawn to read first, and the cells keep their
    /// opacity. The renderer and the legend decide by this.
    pub fn cells_recede(&self, ray_selected: bool) -> bool {
        ray_selected
            && (self.ray || self.visited_cells || self.candidate_space || self.intersection_space)
    }
}

impl Default for Layers {
    fn default() -> Self {
        Self {
            objects: true,
            tested_only: true,
            cells: CellFilter::NonEmpty,
            visited_cells: true,
            ray: true,
            candidate_space: true,
            intersection_space: true,
        }
    }
}

/// Heatmap display settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeatParams {
    /// Value shown at the top of the colour map; larger values saturate.
    pub max: f32,
    /// Colour map.
    pub map: ColourMap,
}

/// Everything that changes per frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameParams {
    /// World to clip space.
    pub clip_from_world: Mat4,
    /// Eye position.
    pub eye_in_world: Vec3,
    /// Viewport size in pixels.
    pub size_px: [u32; 2],
    /// Events shown (the step cursor).
    pub cursor: u32,
    /// The leaf entered at the cursor.
    pub current_leaf: Option<u32>,
    /// The box of the cell pinned in the inspector, outlined in
    /// [`palette::PINNED_CELL`] whatever the cell filter.
    pub pinned: Option<crate::engine::geom::Aabb>,
    /// Layers.
    pub layers: Layers,
    /// Cell colouring.
    pub cell_colour: CellColour,
    /// Opacity of the leaf wireframes.
    pub cell_alpha: f32,
    /// Heatmap instead of the shaded objects.
    pub heat: Option<HeatParams>,
    /// Background colour (display-encoded RGB).
    pub background: [f32; 3],
}

impl FrameParams {
    /// The wireframes' opacity unless a view sets its own.
    pub const DEFAULT_CELL_ALPHA: f32 = 0.5;

    /// A frame of `size_px` pixels seen by `camera` around `bounds` with the given
    /// aspect ratio: the whole record shown, the default layers and colours, no
    /// heatmap. Callers change what their view differs in.
    pub fn new(
        camera: &crate::app::camera::OrbitCamera,
        bounds: &crate::engine::geom::Aabb,
        aspect: f32,
        size_px: [u32; 2],
    ) -> Self {
        Self {
            clip_from_world: camera.clip_from_world(aspect, bounds),
            eye_in_world: camera.eye_in_world(),
            size_px,
            cursor: 0,
            current_leaf: None,
            pinned: None,
            layers: Layers::default(),
            cell_colour: CellColour::default(),
            cell_alpha: Self::DEFAULT_CELL_ALPHA,
            heat: None,
            background: BACKGROUND,
        }
    }
}

/// Background colour of the view (display-encoded RGB).
pub const BACKGROUND: [f32; 3] = [0.09, 0.10, 0.13];
