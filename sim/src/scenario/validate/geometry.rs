//! Checks that need the road built: the track closes and does not overlap itself, and every
//! obstacle stands on the road or its shoulder without blocking the target lane.

use super::validator::Validator;
use crate::road::Road;
use crate::scenario::Scenario;
use crate::world::place_obstacle;

/// How far beyond the road edge an obstacle may stand (the shoulder is 1.5 m of pavement).
const SHOULDER_REACH_M: f64 = 3.0;
/// Gap kept between an obstacle and the target lane's boundary.
const LANE_CLEARANCE_M: f64 = 0.05;

pub(super) fn check(v: &mut Validator, sc: &Scenario) {
    let road = match Road::try_from_config(&sc.road) {
        Ok(road) => road,
        Err(e) => return v.check(&e.field, false, &e.reason),
    };
    let half_lane = road.lane_width / 2.0;
    let target = road.lane_offset(road.target_lane);
    for (k, o) in sc.obstacles.iter().enumerate() {
        let field = |name: &str| format!("obstacles[{k}].{name}");
        v.check(
            &field("s_m"),
            o.s_m < road.length(),
            &format!("must be less than the lap length {:.1} m", road.length()),
        );
        let b = place_obstacle(&road, o, k);
        let offsets: Vec<f64> = b
            .corners()
            .iter()
            .map(|&p| road.frenet(p, 0.0).offset)
            .collect();
        let place = if o.lane.is_some() { "lane" } else { "offset_m" };
        let reach = road.half_width() + SHOULDER_REACH_M;
        v.check(
            &field(place),
            offsets.iter().all(|x| x.abs() <= reach),
            &format!(
                "the obstacle must stand on the road or its shoulder, within {reach:.2} m of \
                 the centre-line"
            ),
        );
        let left_of_lane = offsets
            .iter()
            .all(|x| x - target >= half_lane + LANE_CLEARANCE_M);
        let right_of_lane = offsets
            .iter()
            .all(|x| target - x >= half_lane + LANE_CLEARANCE_M);
        v.check(
            &field(place),
            left_of_lane || right_of_lane,
            &format!(
                "the obstacle overlaps the target lane {} (its centre is {target:.2} m from the \
                 centre-line, {half_lane:.2} m either side): the lane must stay drivable",
                road.target_lane
            ),
        );
    }
}
