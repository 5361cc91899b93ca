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

#[derive(Debug, Clone, Default)]
pub struct SceneMesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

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

    /// A flat band along the road between two left-offsets, from arc length `s0` to `s1`.
    fn band(&mut self, road: &Road, s0: f64, s1: f64, left: f64, right: f64, y: f32, colour: [f32; 3]) {
        let steps = samples_between(road, s0, s1);
        for k in 0..steps {
            let a = s0 + (s1 - s0) * k as f64 / steps as f64;
            let b = s0 + (s1 - s0) * (k + 1) as f64 / steps as f64;
            let corners = [
                to_world(road.point_at(a, right).0, y),
                to_world(road.point_at(b, right).0, y),
                to_world(road.point_at(b, left).0, y),
                to_world(road.point_at(a, left).0, y),
            ];
            self.quad(corners, [0.0, 1.0, 0.0], colour, MATERIAL_PLAIN);
        }
    }

    fn building(&mut self, b: &Building) {
        let c = b.corners();
        let h = b.height as f32;
        let top = c.map(|p| to_world(p, h));
        let bottom = c.map(|p| to_world(p, 0.0));
        self.quad(top, [0.0, 1.0, 0.0], b.colour.map(|x| x * 0.8), MATERIAL_PLAIN);
        for i in 0..4 {
            let j = (i + 1) % 4;
            let (p, q) = (c[i], c[j]);
            // Outward normal of the wall from corner i to corner j (corners run counter-clockwise).
            let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
            let len = dx.hypot(dy);
            let n_planar = [dy / len, -dx / len];
            let normal = [n_planar[0] as f32, 0.0, -n_planar[1] as f32];
            self.quad([bottom[i], bottom[j], top[j], top[i]], normal, b.colour, MATERIAL_FACADE);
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

/// The whole static scene for one scenario.
pub fn build_scene(road: &Road, cfg: &RoadConfig, buildings: &[Building]) -> SceneMesh {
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
    let len = road.length();
    let hw = road.half_width();
    let mw = cfg.marking_width_m;
    m.band(road, 0.0, len, hw + 1.5, hw, ROAD_Y * 0.5, SIDEWALK);
    m.band(road, 0.0, len, -hw, -hw - 1.5, ROAD_Y * 0.5, SIDEWALK);
    m.band(road, 0.0, len, hw, -hw, ROAD_Y, ASPHALT);
    // Solid edge lines just inside both edges.
    m.band(road, 0.0, len, hw - 0.1, hw - 0.1 - mw, PAINT_Y, PAINT);
    m.band(road, 0.0, len, -hw + 0.1 + mw, -hw + 0.1, PAINT_Y, PAINT);
    // Dashed lines between lanes.
    let dash = cfg.dash_length_m;
    let dashes = (len / (2.0 * dash)).floor() as usize;
    let period = len / dashes as f64;
    for lane in 1..road.lanes {
        let offset = road.lane_offset(lane) - road.lane_width / 2.0;
        for k in 0..dashes {
            let s0 = k as f64 * period;
            m.band(road, s0, s0 + dash, offset + mw / 2.0, offset - mw / 2.0, PAINT_Y, PAINT);
        }
    }
    for b in buildings {
        m.building(b);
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
        let m = build_scene(&road, &sc.road, &b);
        assert!(m.indices.iter().all(|&i| (i as usize) < m.vertices.len()));
        assert_eq!(m.indices.len() % 3, 0);
        // Vertex work is paid per camera: keep the scene to a few thousand vertices.
        assert!(m.vertices.len() < 12_000, "{} vertices", m.vertices.len());
        assert!(m.vertices.iter().all(|v| v.position.iter().all(|x| x.is_finite())));
    }
}
