//! The static world beside the road: building footprints laid out from the scenario's layout
//! seed, and the parked obstacles. Physics turns both into colliders, the renderer into boxes.

use crate::road::Road;
use crate::scenario::{BuildingsConfig, ObstacleConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::FRAC_PI_2;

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

/// Paints of parked cars, linear RGB, picked by the obstacle's index.
const CAR_PAINTS: [[f32; 3]; 5] = [
    [0.55, 0.06, 0.05], // red
    [0.08, 0.16, 0.42], // blue
    [0.70, 0.71, 0.72], // silver
    [0.90, 0.90, 0.88], // white
    [0.06, 0.06, 0.07], // black
];

/// How close (m) a building may come to a stretch of road other than the one it lines before
/// it is left out: a hairpin's inside has no room for a row of houses.
const FOREIGN_ROAD_CLEARANCE_M: f64 = 0.25;
/// Buildings further apart than this along the road count as lining different stretches.
const SAME_STRETCH_M: f64 = 30.0;
/// How many times a building is pushed away from the road before it is given up.
const MAX_PUSHES: usize = 30;

/// The box of one obstacle of the scenario; `index` picks its paint.
pub fn place_obstacle(road: &Road, o: &ObstacleConfig, index: usize) -> Building {
    let offset = match (o.lane, o.offset_m) {
        (Some(lane), _) => road.lane_offset(lane),
        (None, Some(offset)) => offset,
        (None, None) => 0.0,
    };
    let (centre, heading) = road.point_at(o.s_m, offset);
    Building {
        centre,
        heading: heading + o.heading_deg.to_radians(),
        length: o.length_m,
        depth: o.width_m,
        height: o.height_m,
        colour: CAR_PAINTS[index % CAR_PAINTS.len()],
    }
}

/// Every obstacle of the scenario, in file order.
pub fn place_obstacles(road: &Road, obstacles: &[ObstacleConfig]) -> Vec<Building> {
    obstacles
        .iter()
        .enumerate()
        .map(|(k, o)| place_obstacle(road, o, k))
        .collect()
}

/// Lays out buildings on both sides of the road, deterministically from `cfg.layout_seed`.
/// Each building's nearest corner keeps at least the drawn setback from the road edge.
pub fn layout_buildings(road: &Road, cfg: &BuildingsConfig) -> Vec<Building> {
    layout_buildings_around(road, cfg, &[])
}

/// As [`layout_buildings`], leaving out any building that would stand on another stretch of
/// the road, on a building of another stretch, or on one of `keep_clear` (the obstacles).
pub fn layout_buildings_around(
    road: &Road,
    cfg: &BuildingsConfig,
    keep_clear: &[Building],
) -> Vec<Building> {
    // Buildings are tested only against those near them, not against every one placed so far:
    // a lap lined every 2 m holds 20 000 of them.
    layout(road, cfg, keep_clear, &mut FootprintGrid::default())
}

/// The layout, with `neighbours` finding the buildings already placed that may overlap a new one.
fn layout(
    road: &Road,
    cfg: &BuildingsConfig,
    keep_clear: &[Building],
    neighbours: &mut impl Neighbours,
) -> Vec<Building> {
    let mut near = Vec::new();
    // The obstacles too are looked for near each building only: a lap may park thousands.
    let clear_index = FootprintGrid::of(keep_clear);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.layout_seed);
    let mut out: Vec<(f64, Building)> = Vec::new();
    let draw = |rng: &mut ChaCha8Rng, r: crate::scenario::Range| r.lerp(rng.random::<f64>());
    let palette: Vec<[f32; 3]> = if cfg.colours.is_empty() {
        FACADES.to_vec()
    } else {
        cfg.colours.iter().map(|c| c.map(|x| x as f32)).collect()
    };
    let jitter = cfg.colour_jitter as f32;
    for side in [1.0f64, -1.0] {
        let mut s = draw(&mut rng, cfg.spacing_m) * 0.5;
        while s < road.length() - 1.0 {
            let length = draw(&mut rng, cfg.length_m);
            let depth = draw(&mut rng, cfg.depth_m);
            let height = draw(&mut rng, cfg.height_m);
            let setback = draw(&mut rng, cfg.setback_m);
            let shift = rng.random::<f32>() * (2.0 * jitter) - jitter;
            let base = palette[rng.random_range(0..palette.len())];
            let colour = base.map(|c| (c + shift).clamp(0.0, 1.0));
            let mut offset = side * (road.half_width() + setback + depth / 2.0);
            let mut placed = None;
            for _ in 0..MAX_PUSHES {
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
                    placed = Some(b);
                    break;
                }
                offset += side * (setback - nearest + 0.05);
            }
            let spacing = draw(&mut rng, cfg.spacing_m).max(length + 1.0);
            // Keep the last building clear of the first one across the lap's seam.
            let clear_of_seam =
                s + length / 2.0 < road.length() - length.max(cfg.spacing_m.min) / 2.0;
            if let Some(b) = placed.filter(|_| clear_of_seam) {
                let fits = clear_of_road(road, &b)
                    && {
                        clear_index.near(&b, &mut near);
                        !near.iter().any(|&k| footprints_overlap(&keep_clear[k], &b))
                    }
                    && {
                        neighbours.near(&b, &mut near);
                        !near.iter().any(|&k| {
                            let (s_other, other) = &out[k];
                            road.arc_distance(s, *s_other).abs() > SAME_STRETCH_M
                                && footprints_overlap(other, &b)
                        })
                    };
                if fits {
                    neighbours.insert(out.len(), &b);
                    out.push((s, b));
                }
            }
            s += spacing;
        }
    }
    out.into_iter().map(|(_, b)| b).collect()
}

/// Side of the square cells of [`FootprintGrid`]: about a building's size.
const GRID_CELL_M: f64 = 20.0;
/// Added around each footprint's bounding box, so that rounding in the corners can never hide
/// a pair that [`footprints_overlap`] would call overlapping.
const GRID_MARGIN_M: f64 = 0.01;

/// A uniform grid over the plane: each cell lists the footprints whose bounding box (plus a
/// margin) reaches into it. Two footprints that overlap share a cell, so the footprints listed
/// in the cells of a box's bounding box include every one it may overlap.
#[derive(Default)]
pub struct FootprintGrid {
    cells: std::collections::HashMap<(i64, i64), Vec<usize>>,
}

/// The buildings placed so far, by index, and which of them may overlap a new one.
trait Neighbours {
    fn insert(&mut self, index: usize, b: &Building);
    /// Fills `out` with the indices of the placed footprints that may overlap `b`: every one
    /// that does, perhaps more than once, and perhaps others.
    fn near(&self, b: &Building, out: &mut Vec<usize>);
}

impl Neighbours for FootprintGrid {
    fn insert(&mut self, index: usize, b: &Building) {
        let [xs, ys] = Self::cells_of(b);
        for x in xs {
            for y in ys.clone() {
                self.cells.entry((x, y)).or_default().push(index);
            }
        }
    }

    fn near(&self, b: &Building, out: &mut Vec<usize>) {
        out.clear();
        let [xs, ys] = Self::cells_of(b);
        for x in xs {
            for y in ys.clone() {
                out.extend(self.cells.get(&(x, y)).into_iter().flatten());
            }
        }
    }
}

impl FootprintGrid {
    /// The grid of `boxes`, each listed under its index in the slice.
    pub fn of(boxes: &[Building]) -> FootprintGrid {
        let mut grid = FootprintGrid::default();
        for (k, b) in boxes.iter().enumerate() {
            grid.insert(k, b);
        }
        grid
    }

    /// The indices of the boxes that may overlap `b`'s footprint: every one whose footprint
    /// does (or comes within the grid's margin of it), perhaps more than once, perhaps others.
    pub fn candidates(&self, b: &Building, out: &mut Vec<usize>) {
        self.near(b, out);
    }

    /// The range of cells `b`'s bounding box covers, in x and in y.
    fn cells_of(b: &Building) -> [std::ops::RangeInclusive<i64>; 2] {
        let corners = b.corners();
        [0, 1].map(|axis| {
            let lo = corners
                .iter()
                .map(|p| p[axis])
                .fold(f64::INFINITY, f64::min);
            let hi = corners
                .iter()
                .map(|p| p[axis])
                .fold(f64::NEG_INFINITY, f64::max);
            let cell = |x: f64| (x / GRID_CELL_M).floor() as i64;
            cell(lo - GRID_MARGIN_M)..=cell(hi + GRID_MARGIN_M)
        })
    }
}

/// No point of the footprint (corners, edge midpoints, centre) on or next to any road.
fn clear_of_road(road: &Road, b: &Building) -> bool {
    let c = b.corners();
    let mid = |p: [f64; 2], q: [f64; 2]| [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
    let points = [
        c[0],
        c[1],
        c[2],
        c[3],
        mid(c[0], c[1]),
        mid(c[1], c[2]),
        mid(c[2], c[3]),
        mid(c[3], c[0]),
        b.centre,
    ];
    points
        .iter()
        .all(|&p| -road.frenet(p, 0.0).edge_distance >= FOREIGN_ROAD_CLEARANCE_M)
}

/// Separating-axis test of two footprints (rectangles in the plane).
pub fn footprints_overlap(a: &Building, b: &Building) -> bool {
    let (ca, cb) = (a.corners(), b.corners());
    [
        a.heading,
        a.heading + FRAC_PI_2,
        b.heading,
        b.heading + FRAC_PI_2,
    ]
    .iter()
    .all(|&axis| {
        let (ux, uy) = (axis.cos(), axis.sin());
        let span = |cs: &[[f64; 2]; 4]| {
            cs.iter()
                .map(|p| p[0] * ux + p[1] * uy)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                    (lo.min(x), hi.max(x))
                })
        };
        let ((a0, a1), (b0, b1)) = (span(&ca), span(&cb));
        a0 < b1 && b0 < a1
    })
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

    /// Issue 32: the boxes the index hands out for a car-sized query are those near it, the
    /// same whether the lap parks 40 boxes near the car or 12 000 along its whole length, and
    /// they include every box that overlaps the query.
    #[test]
    fn index_candidates_do_not_depend_on_far_boxes() {
        let mut sc = Scenario::ring();
        sc.road.shape = crate::scenario::RoadShape::Ring { radius_m: 1000.0 };
        let road = Road::from_config(&sc.road);
        let parked = |s: f64, offset: f64| {
            let (centre, heading) = road.point_at(s, offset);
            Building {
                centre,
                heading: heading + 0.3 * (s * 0.7).sin(),
                length: 4.4,
                depth: 1.8,
                height: 1.5,
                colour: [0.5; 3],
            }
        };
        // Every 0.5 m on both sides of the lap, askew: neighbours overlap each other.
        let every: Vec<Building> = (0..(road.length() / 0.5) as usize)
            .flat_map(|k| {
                let s = k as f64 * 0.5;
                [parked(s, -3.0), parked(s, 3.0)]
            })
            .collect();
        let near_car: Vec<Building> = every
            .iter()
            .copied()
            .filter(|b| road.arc_distance(road.frenet(b.centre, 0.0).s, 100.0).abs() < 40.0)
            .collect();
        let (all_index, near_index) = (FootprintGrid::of(&every), FootprintGrid::of(&near_car));
        let mut found = Vec::new();
        for s in [90.0, 100.0, 110.0] {
            for offset in [-3.5, -1.75, 0.0, 1.75] {
                let car = parked(s, offset);
                all_index.candidates(&car, &mut found);
                let mut from_all: Vec<_> = found.iter().map(|&k| every[k]).collect();
                near_index.candidates(&car, &mut found);
                let mut from_near: Vec<_> = found.iter().map(|&k| near_car[k]).collect();
                let key = |b: &Building| (b.centre[0].to_bits(), b.centre[1].to_bits());
                from_all.sort_by_key(key);
                from_all.dedup();
                from_near.sort_by_key(key);
                from_near.dedup();
                assert_eq!(from_all, from_near, "at s {s}, offset {offset}");
                assert!(
                    from_all.len() < 400,
                    "{} candidates of {}",
                    from_all.len(),
                    every.len()
                );
                for b in every.iter().filter(|b| footprints_overlap(b, &car)) {
                    assert!(
                        from_all.contains(b),
                        "missed an overlapping box at {:?}",
                        b.centre
                    );
                }
            }
        }
    }

    /// Every placed building, the way the layout looked for overlaps before the grid.
    #[derive(Default)]
    struct Everyone(usize);

    impl Neighbours for Everyone {
        fn insert(&mut self, _: usize, _: &Building) {
            self.0 += 1;
        }
        fn near(&self, _: &Building, out: &mut Vec<usize>) {
            out.clear();
            out.extend(0..self.0);
        }
    }

    /// The grid, counting the candidates it hands out.
    #[derive(Default)]
    struct Counted(
        FootprintGrid,
        std::cell::Cell<usize>,
        std::cell::Cell<usize>,
    );

    impl Neighbours for Counted {
        fn insert(&mut self, index: usize, b: &Building) {
            self.0.insert(index, b);
        }
        fn near(&self, b: &Building, out: &mut Vec<usize>) {
            self.0.near(b, out);
            self.1.set(self.1.get() + out.len());
            self.2.set(self.2.get() + 1);
        }
    }

    /// A ring of radius `r` lined densely: a building (1 m long) every 2 m on both sides.
    fn dense_ring(r: f64) -> Scenario {
        let mut sc = Scenario::ring();
        sc.road.shape = crate::scenario::RoadShape::Ring { radius_m: r };
        sc.buildings.spacing_m = crate::scenario::Range { min: 2.0, max: 2.0 };
        sc.buildings.length_m = crate::scenario::Range { min: 1.0, max: 1.0 };
        sc
    }

    /// Issue 17: the grid finds the same buildings as testing every pair did, on every shipped
    /// scenario (obstacles kept clear) and on a dense ring.
    #[test]
    fn the_grid_lays_out_the_same_buildings_as_every_pair() {
        let mut scenarios: Vec<Scenario> = crate::scenario::registered_names()
            .iter()
            .filter_map(|n| crate::scenario::load(n).ok())
            .map(|l| l.scenario)
            .collect();
        assert!(scenarios.len() >= 7);
        scenarios.push(dense_ring(200.0));
        for sc in &scenarios {
            let road = Road::from_config(&sc.road);
            let obstacles = place_obstacles(&road, &sc.obstacles);
            let grid = layout_buildings_around(&road, &sc.buildings, &obstacles);
            let every = layout(&road, &sc.buildings, &obstacles, &mut Everyone::default());
            assert_eq!(grid, every, "{}", sc.id);
        }
    }

    /// Issue 17: the work per building stays flat as the lap grows (it grew with the number of
    /// buildings placed, so a lap ten times longer took a hundred times longer to build).
    #[test]
    fn overlap_tests_per_building_do_not_grow_with_the_lap() {
        let per_query = |r: f64| {
            let sc = dense_ring(r);
            let road = Road::from_config(&sc.road);
            let mut grid = Counted::default();
            let placed = layout(&road, &sc.buildings, &[], &mut grid).len();
            assert!(
                placed as f64 > 0.8 * road.length(),
                "{placed} buildings at R = {r}"
            );
            grid.1.get() as f64 / grid.2.get() as f64
        };
        let (small, large) = (per_query(100.0), per_query(1000.0));
        assert!(
            large < 40.0,
            "{large} candidates per building at R = 1000 m"
        );
        assert!(
            large < 2.0 * small,
            "{small} at R = 100 m, {large} at R = 1000 m"
        );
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
