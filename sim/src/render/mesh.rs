//! Builds the static scene (ground, road, lane markings, buildings) as one triangle mesh,
//! shared by every camera. Vertices live in the render world: x east, y up, z = −(planar y).

use crate::road::Road;
use crate::scenario::RoadConfig;
use crate::world::Building;
use bytemuck::{Pod, Zeroable};

/// Surface kinds the fragment shader adds detail to (stored in the colour's alpha).
pub const MATERIAL_PLAIN: f32 = 0.0;
pub const MATERIAL_FACADE: f32 = 1.0;
pub const MATERIAL_GRASS: f32 = 2.0;

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    /// Linear RGB and the material code.
    pub colour: [f32; 4],
}

/// A piece of the scene that is drawn or skipped as a whole, by its bounding sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chunk {
    pub first_index: u32,
    pub index_count: u32,
    pub centre: [f32; 3],
    /// Infinite for pieces every camera sees (the ground).
    pub radius: f32,
}

/// The static scene: one vertex and index buffer, cut into chunks along the road so that a
/// camera only pays for the geometry in front of it.
#[derive(Debug, Clone, Default)]
pub struct SceneMesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
    pub chunks: Vec<Chunk>,
}

/// Along-road length of one chunk.
const CHUNK_M: f64 = 20.0;

const ASPHALT: [f32; 3] = [0.20, 0.20, 0.22];
const PAINT: [f32; 3] = [0.92, 0.92, 0.90];
const GRASS: [f32; 3] = [0.24, 0.42, 0.18];
const SIDEWALK: [f32; 3] = [0.55, 0.54, 0.52];

/// Heights above the ground that keep coplanar layers apart in the depth buffer.
const ROAD_Y: f32 = 0.02;
const PAINT_Y: f32 = 0.04;

fn to_world(p: [f64; 2], y: f32) -> [f32; 3] {
    [p[0] as f32, y, -p[1] as f32]
}

impl SceneMesh {
    fn quad(&mut self, corners: [[f32; 3]; 4], normal: [f32; 3], colour: [f32; 3], material: f32) {
        let base = self.vertices.len() as u32;
        for position in corners {
            self.vertices.push(Vertex {
                position,
                normal,
                colour: [colour[0], colour[1], colour[2], material],
            });
        }
        // Wound counter-clockwise seen from the normal's side; culling is off anyway.
        self.indices
            .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }

    /// A flat band along the road between two left-offsets, from arc length `s0` to `s1`,
    /// as a strip of quads sharing their edges.
    #[allow(clippy::too_many_arguments)]
    fn band(
        &mut self,
        road: &Road,
        s0: f64,
        s1: f64,
        left: f64,
        right: f64,
        y: f32,
        colour: [f32; 3],
    ) {
        let steps = samples_between(road, s0, s1);
        let base = self.vertices.len() as u32;
        for k in 0..=steps {
            let s = s0 + (s1 - s0) * k as f64 / steps as f64;
            for offset in [right, left] {
                self.vertices.push(Vertex {
                    position: to_world(road.point_at(s, offset).0, y),
                    normal: [0.0, 1.0, 0.0],
                    colour: [colour[0], colour[1], colour[2], MATERIAL_PLAIN],
                });
            }
        }
        for k in 0..steps as u32 {
            let (r0, l0, r1, l1) = (
                base + 2 * k,
                base + 2 * k + 1,
                base + 2 * k + 2,
                base + 2 * k + 3,
            );
            self.indices.extend_from_slice(&[r0, r1, l1, r0, l1, l0]);
        }
    }

    /// Closes the geometry added since `first_index` into a chunk.
    fn close_chunk(&mut self, first_index: usize, always_visible: bool) {
        let idx = &self.indices[first_index..];
        if idx.is_empty() {
            return;
        }
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for &i in idx {
            let p = self.vertices[i as usize].position;
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let centre = [0, 1, 2].map(|k| (lo[k] + hi[k]) / 2.0);
        let radius = [0, 1, 2]
            .map(|k| (hi[k] - lo[k]) / 2.0)
            .iter()
            .map(|h| h * h)
            .sum::<f32>()
            .sqrt();
        self.chunks.push(Chunk {
            first_index: first_index as u32,
            index_count: idx.len() as u32,
            centre,
            radius: if always_visible {
                f32::INFINITY
            } else {
                radius
            },
        });
    }

    fn building(&mut self, b: &Building) {
        self.cuboid(b, 0.0, b.height as f32, MATERIAL_FACADE);
    }

    /// A parked car: a body on dark wheels' height and a glassy cabin on top, from its box.
    fn parked_car(&mut self, b: &Building) {
        let h = b.height as f32;
        let body_bottom = 0.25f32.min(h * 0.2);
        let body_top = h * 0.6;
        self.cuboid(b, body_bottom, body_top, MATERIAL_PLAIN);
        let cabin = Building {
            length: b.length * 0.55,
            depth: b.depth * 0.9,
            centre: {
                // The cabin sits a little behind the middle.
                let back = -b.length * 0.08;
                [
                    b.centre[0] + back * b.heading.cos(),
                    b.centre[1] + back * b.heading.sin(),
                ]
            },
            colour: [0.08, 0.10, 0.13],
            ..*b
        };
        self.cuboid(&cabin, body_top, h, MATERIAL_PLAIN);
        let under = Building {
            colour: [0.03, 0.03, 0.03],
            depth: b.depth * 0.95,
            length: b.length * 0.9,
            ..*b
        };
        self.cuboid(&under, 0.0, body_bottom, MATERIAL_PLAIN);
    }

    /// A box of footprint `b` from height `y0` to `y1`: a roof and four walls.
    fn cuboid(&mut self, b: &Building, y0: f32, y1: f32, wall_material: f32) {
        let c = b.corners();
        let top = c.map(|p| to_world(p, y1));
        let bottom = c.map(|p| to_world(p, y0));
        self.quad(
            top,
            [0.0, 1.0, 0.0],
            b.colour.map(|x| x * 0.8),
            MATERIAL_PLAIN,
        );
        for i in 0..4 {
            let j = (i + 1) % 4;
            let (p, q) = (c[i], c[j]);
            // Outward normal of the wall from corner i to corner j (corners run counter-clockwise).
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            let len = dx.hypot(dy);
            let n_planar = [dy / len, -dx / len];
            let normal = [n_planar[0] as f32, 0.0, -n_planar[1] as f32];
            self.quad(
                [bottom[i], bottom[j], top[j], top[i]],
                normal,
                b.colour,
                wall_material,
            );
        }
    }
}

/// Segments that keep the chord error of a band under ~1 cm.
fn samples_between(road: &Road, s0: f64, s1: f64) -> usize {
    let (_, _, curvature) = road.pose_at((s0 + s1) / 2.0);
    let max_len = if curvature.abs() > 1e-9 {
        (8.0 * 0.01 / curvature.abs()).sqrt().clamp(0.5, 8.0)
    } else {
        8.0
    };
    ((s1 - s0) / max_len).ceil().max(1.0) as usize
}

/// The chunk `c` whose stretch `[c · chunk_len, (c + 1) · chunk_len)` holds arc length `s`,
/// computed exactly as the chunk's own bounds are, so that a box on a boundary lands where it
/// always did; none for `s` past the last chunk's end (rounding can leave a sliver there).
fn chunk_of(s: f64, chunks: usize, chunk_len: f64) -> Option<usize> {
    let guess = (s / chunk_len).floor();
    if !guess.is_finite() {
        return None;
    }
    let guess = guess as i64;
    (guess - 1..=guess + 1)
        .filter(|&c| c >= 0 && (c as usize) < chunks)
        .map(|c| c as usize)
        .find(|&c| s >= c as f64 * chunk_len && s < (c + 1) as f64 * chunk_len)
}

/// The boxes of each chunk, in their given order: a box belongs to the chunk of its centre.
fn boxes_by_chunk<'a>(
    road: &Road,
    boxes: &'a [Building],
    chunks: usize,
    chunk_len: f64,
) -> Vec<Vec<&'a Building>> {
    let mut in_chunk = vec![Vec::new(); chunks];
    for b in boxes {
        if let Some(c) = chunk_of(road.frenet(b.centre, 0.0).s, chunks, chunk_len) {
            in_chunk[c].push(b);
        }
    }
    in_chunk
}

/// The whole static scene for one scenario.
pub fn build_scene(
    road: &Road,
    cfg: &RoadConfig,
    buildings: &[Building],
    obstacles: &[Building],
) -> SceneMesh {
    let mut m = SceneMesh::default();
    let extent = buildings
        .iter()
        .flat_map(|b| b.centre)
        .fold(100.0f64, |a, c| a.max(c.abs()))
        + 400.0;
    let e = extent as f32;
    m.quad(
        [[-e, 0.0, -e], [-e, 0.0, e], [e, 0.0, e], [e, 0.0, -e]],
        [0.0, 1.0, 0.0],
        GRASS,
        MATERIAL_GRASS,
    );
    m.close_chunk(0, true);
    let len = road.length();
    let hw = road.half_width();
    let mw = cfg.marking_width_m;
    let dash = cfg.dash_length_m;
    let dashes = (len / (2.0 * dash)).floor().max(1.0) as usize;
    let period = len / dashes as f64;
    let chunks = (len / CHUNK_M).ceil().max(1.0) as usize;
    let chunk_len = len / chunks as f64;
    // Each dash, building and obstacle is sorted into its chunk once, not looked for in every
    // chunk: a long lap has thousands of each.
    let mut dashes_in = vec![Vec::new(); chunks];
    for k in 0..dashes {
        let s0 = k as f64 * period;
        if let Some(c) = chunk_of(s0, chunks, chunk_len) {
            dashes_in[c].push(s0);
        }
    }
    let buildings_in = boxes_by_chunk(road, buildings, chunks, chunk_len);
    let obstacles_in = boxes_by_chunk(road, obstacles, chunks, chunk_len);
    for c in 0..chunks {
        let first = m.indices.len();
        let (a, b) = (c as f64 * chunk_len, (c + 1) as f64 * chunk_len);
        m.band(road, a, b, hw + 1.5, hw, ROAD_Y * 0.5, SIDEWALK);
        m.band(road, a, b, -hw, -hw - 1.5, ROAD_Y * 0.5, SIDEWALK);
        m.band(road, a, b, hw, -hw, ROAD_Y, ASPHALT);
        // Solid edge lines just inside both edges.
        m.band(road, a, b, hw - 0.1, hw - 0.1 - mw, PAINT_Y, PAINT);
        m.band(road, a, b, -hw + 0.1 + mw, -hw + 0.1, PAINT_Y, PAINT);
        // Dashed lines between lanes: each dash belongs to the chunk where it starts.
        for lane in 1..road.lanes {
            let offset = road.lane_offset(lane) - road.lane_width / 2.0;
            for &s0 in &dashes_in[c] {
                m.band(
                    road,
                    s0,
                    s0 + dash,
                    offset + mw / 2.0,
                    offset - mw / 2.0,
                    PAINT_Y,
                    PAINT,
                );
            }
        }
        for bld in &buildings_in[c] {
            m.building(bld);
        }
        for car in &obstacles_in[c] {
            m.parked_car(car);
        }
        m.close_chunk(first, false);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::world::layout_buildings;

    #[test]
    fn ring_scene_is_small_and_well_formed() {
        let sc = Scenario::ring();
        let road = Road::from_config(&sc.road);
        let b = layout_buildings(&road, &sc.buildings);
        let m = build_scene(&road, &sc.road, &b, &[]);
        assert!(m.indices.iter().all(|&i| (i as usize) < m.vertices.len()));
        assert_eq!(m.indices.len() % 3, 0);
        // Vertex work is paid per camera: keep the scene to a few thousand vertices.
        assert!(m.vertices.len() < 12_000, "{} vertices", m.vertices.len());
        assert!(m
            .vertices
            .iter()
            .all(|v| v.position.iter().all(|x| x.is_finite())));
        // Chunks tile the index buffer exactly, in order.
        let mut next = 0;
        for c in &m.chunks {
            assert_eq!(c.first_index, next);
            next += c.index_count;
        }
        assert_eq!(next as usize, m.indices.len());
        assert!(m.chunks.len() > 10);
    }

    /// Issue 17: a box or dash sorted straight into its chunk lands in the chunk whose bounds
    /// hold it, as the search through every chunk found, boundaries and the lap's end included.
    #[test]
    fn chunk_of_agrees_with_every_chunks_bounds() {
        let len = std::f64::consts::TAU * 3180.0;
        let chunks = (len / CHUNK_M).ceil() as usize;
        let chunk_len = len / chunks as f64;
        let search = |s: f64| {
            (0..chunks).find(|&c| s >= c as f64 * chunk_len && s < (c + 1) as f64 * chunk_len)
        };
        let mut probes = vec![-1.0, len, len - 1e-9, f64::NAN];
        for c in 0..=chunks {
            let a = c as f64 * chunk_len;
            probes.extend([a, a.next_down(), a.next_up(), a + chunk_len / 2.0]);
        }
        for s in probes {
            assert_eq!(chunk_of(s, chunks, chunk_len), search(s), "s = {s}");
        }
    }
}
