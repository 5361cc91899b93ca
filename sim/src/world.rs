//! The static world beside the road: building footprints laid out from the scenario's layout
//! seed. Physics turns them into colliders, the renderer into boxes.

use crate::road::Road;
use crate::scenario::BuildingsConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A box standing on the ground, its long side along the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Building {
    /// Footprint centre in planar coordinates.
    pub centre: [f64; 2],
    /// Heading of the box's length axis.
    pub heading: f64,
    /// Size along the road, across it, and up.
    pub length: f64,
    pub depth: f64,
    pub height: f64,
    /// Facade colour, linear RGB in [0, 1].
    pub colour: [f32; 3],
}

impl Building {
    /// The four footprint corners.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (c, s) = (self.heading.cos(), self.heading.sin());
        let (hl, hd) = (self.length / 2.0, self.depth / 2.0);
        [(hl, hd), (-hl, hd), (-hl, -hd), (hl, -hd)].map(|(u, v)| {
            [
                self.centre[0] + u * c - v * s,
                self.centre[1] + u * s + v * c,
            ]
        })
    }
}

const FACADES: [[f32; 3]; 8] = [
    [0.78, 0.72, 0.62], // sandstone
    [0.62, 0.62, 0.64], // concrete
    [0.62, 0.32, 0.24], // brick
    [0.35, 0.47, 0.60], // blue glass
    [0.88, 0.87, 0.84], // white render
    [0.50, 0.42, 0.36], // brown
    [0.72, 0.60, 0.38], // ochre
    [0.40, 0.52, 0.45], // green-grey
];

/// Lays out buildings on both sides of the road, deterministically from `cfg.layout_seed`.
/// Each building's nearest corner keeps at least the drawn setback from the road edge.
pub fn layout_buildings(road: &Road, cfg: &BuildingsConfig) -> Vec<Building> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.layout_seed);
    let mut out = Vec::new();
    let draw = |rng: &mut ChaCha8Rng, r: crate::scenario::Range| r.lerp(rng.random::<f64>());
    for side in [1.0f64, -1.0] {
        let mut s = draw(&mut rng, cfg.spacing_m) * 0.5;
        while s < road.length() - 1.0 {
            let length = draw(&mut rng, cfg.length_m);
            let depth = draw(&mut rng, cfg.depth_m);
            let height = draw(&mut rng, cfg.height_m);
            let setback = draw(&mut rng, cfg.setback_m);
            let jitter = rng.random::<f32>() * 0.16 - 0.08;
            let base = FACADES[rng.random_range(0..FACADES.len())];
            let colour = base.map(|c| (c + jitter).clamp(0.0, 1.0));
            let mut offset = side * (road.half_width() + setback + depth / 2.0);
            let building = loop {
                let (centre, heading) = road.point_at(s, offset);
                let b = Building {
                    centre,
                    heading,
                    length,
                    depth,
                    height,
                    colour,
                };
                // On a bend a box's corners come nearer the road than its middle: push it out.
                let nearest = b
                    .corners()
                    .iter()
                    .map(|&p| road.frenet(p, heading).edge_distance)
                    .fold(f64::INFINITY, |a, d| a.min(-d));
                if nearest >= setback - 1e-6 {
                    break b;
                }
                offset += side * (setback - nearest + 0.05);
            };
            let spacing = draw(&mut rng, cfg.spacing_m).max(length + 1.0);
            // Keep the last building clear of the first one across the lap's seam.
            if s + length / 2.0 < road.length() - length.max(cfg.spacing_m.min) / 2.0 {
                out.push(building);
            }
            s += spacing;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn layout_is_deterministic_and_clear_of_the_road() {
        let sc = Scenario::ring();
        let road = Road::from_config(&sc.road);
        let a = layout_buildings(&road, &sc.buildings);
        let b = layout_buildings(&road, &sc.buildings);
        assert_eq!(a, b);
        assert!(
            a.len() > 20,
            "both sides should be lined: {} buildings",
            a.len()
        );
        let outer = a
            .iter()
            .filter(|b| road.frenet(b.centre, 0.0).offset > 0.0)
            .count();
        assert!(
            outer > 5 && a.len() - outer > 5,
            "outer {outer} of {}",
            a.len()
        );
        for b in &a {
            for p in b.corners() {
                let f = road.frenet(p, 0.0);
                assert!(
                    -f.edge_distance >= sc.buildings.setback_m.min - 1e-6,
                    "corner {p:?} is {} m from the edge",
                    -f.edge_distance
                );
            }
        }
    }

    #[test]
    fn another_layout_seed_moves_buildings() {
        let mut sc = Scenario::ring();
        let road = Road::from_config(&sc.road);
        let a = layout_buildings(&road, &sc.buildings);
        sc.buildings.layout_seed += 1;
        assert_ne!(a, layout_buildings(&road, &sc.buildings));
    }
}
